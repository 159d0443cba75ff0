// MAIN: the per-cycle calls around FB_MagBotStream. Task: 1 ms, the task that owns the XPlanar movers' PLC
// interface. Enabling the movers and moving them to the MagBot's start pose are left to the machine's own program
// (docs/hardware.md, "Commissioning"); this shows the order within a cycle, as in Beckhoff's examples:
//   1. read this cycle's controller wrenches (scope data, prepared by PRG_MagBotXpu in its own task),
//   2. the state machine (fbStream) gives its commands and setpoints,
//   3. aMovers[i].Update() sends them and reads the movers' state for the next cycle,
//   4. the optional IMU.
PROGRAM MAIN
VAR
    aMovers     : ARRAY [1..GVL_MagBot.cMovers] OF MC_PlanarMover;  // link [1] to the alpha mover, [2] to beta
    fbStream    : FB_MagBotStream;
    aWrench     : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;     // controller forces and torques, N and Nm
    bWrenchValid: BOOL;
    // Controller wrenches from the XPlanar's scope data (TF5890 Tc3_XPlanarUtility, "Access to scope parameters":
    // TcIoMover(i).ScopeAdr.GetOutputForce() is a POINTER TO MoverVector). Without that library, delete this
    // block, PRG_MagBotXpu and its task, and leave bWrenchValid FALSE: the studies that need wrenches say so.
    pForce      : POINTER TO MoverVector;
    vForce      : MoverVector;
    nForces     : INT;                                              // movers whose force pointer was valid
    nMover      : INT;
    aXpuMover   : ARRAY [1..GVL_MagBot.cMovers] OF INT := [1, 2];  // index of each mover in the processing unit
    // Optional IMU on the platform (gear-ratio calibration): map its process data here, e.g. from an EtherCAT
    // inclinometer terminal; the names below are placeholders for the machine's own I/O.
    fImuAlpha   AT %I* : LREAL;     // deg
    fImuBeta    AT %I* : LREAL;     // deg
    bImuOk      AT %I* : BOOL;
    nImuCounter AT %I* : UINT;      // the IMU's own sample counter (or toggle bit): changes with every new sample
    nImuCounterSeen : UINT;
    bImuSeen    : BOOL;
END_VAR

// 1. Wrenches of this cycle. The environment is initialised once by PRG_MagBotXpu in a slower task; here only
// the scope data are read, and a pointer of 0 means no wrench this cycle (cFeatureWrench cleared), never a read.
bWrenchValid := FALSE;
IF PRG_MagBotXpu.bReady THEN
    nForces := 0;
    FOR nMover := 1 TO GVL_MagBot.cMovers DO
        pForce := PRG_MagBotXpu.ipXpu.TcIoMover(aXpuMover[nMover]).ScopeAdr.GetOutputForce();
        IF pForce <> 0 THEN
            vForce := pForce^;
            aWrench[nMover, 1] := vForce.x; aWrench[nMover, 2] := vForce.y; aWrench[nMover, 3] := vForce.z;
            aWrench[nMover, 4] := vForce.a; aWrench[nMover, 5] := vForce.b; aWrench[nMover, 6] := vForce.c;
            nForces := nForces + 1;
        END_IF
    END_FOR
    bWrenchValid := nForces = GVL_MagBot.cMovers;
END_IF

// 2. The stream: its commands and this cycle's setpoints.
fbStream(aMovers := aMovers, aWrench := aWrench, bWrenchValid := bWrenchValid);

// 3. After the state machine, as in Beckhoff's example: the commands of this cycle leave in this cycle.
FOR nMover := 1 TO GVL_MagBot.cMovers DO
    aMovers[nMover].Update();
END_FOR

// 4. IMU (optional): a sample is new only when the IMU's counter moved; nSamples counts new samples only, so
// Python's staleness check sees an IMU that stopped delivering.
IF bImuOk AND (NOT bImuSeen OR nImuCounter <> nImuCounterSeen) THEN
    nImuCounterSeen := nImuCounter;
    bImuSeen := TRUE;
    GVL_MagBot.stImu.fTime := GVL_MagBot.stStatus.fTime;
    GVL_MagBot.stImu.aTilt[1] := fImuAlpha;
    GVL_MagBot.stImu.aTilt[2] := fImuBeta;
    GVL_MagBot.stImu.nSamples := GVL_MagBot.stImu.nSamples + 1;
END_IF
GVL_MagBot.stImu.nValid := SEL(bImuOk, 0, 1);
END_PROGRAM
