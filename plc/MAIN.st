// MAIN: a minimal program around FB_MagBotStream. Task: 1 ms, the same task as the XPlanar movers' PLC interface.
// Enabling the movers, moving them to the MagBot's start pose and the environment setup are left to the
// machine's own program (see docs/hardware.md); this only shows the per-cycle calls.
PROGRAM MAIN
VAR
    Mover1      : MC_PlanarMover;   // linked to the mover that carries the alpha drive
    Mover2      : MC_PlanarMover;   // linked to the mover that carries the beta drive
    fbStream    : FB_MagBotStream;
    aWrench     : ARRAY [1..2, 1..6] OF LREAL;  // the controllers' output forces and torques, N and Nm
    bWrenchValid: BOOL := FALSE;
    // Controller wrenches from the XPlanar's scope data (TF5890 Tc3_XPlanarUtility, "Access to scope parameters":
    // ipXpu.TcIoMover(i).ScopeAdr.GetOutputForce()^ is a MoverVector). Without that library, delete this block
    // and leave bWrenchValid FALSE: the studies that need wrenches then say so.
    fbXPlanarEnvironment : FB_TcIoXPlanarEnvironment;
    ipXpu       : I_TcIoXPlanarProcessingUnit;
    bXpuReady   : BOOL;
    vForce      : MoverVector;
    nMover      : INT;
    aXpuMover   : ARRAY [1..2] OF INT := [1, 2];    // index of Mover1, Mover2 in the processing unit: check yours
    // Optional IMU on the platform (gear-ratio calibration): map its process data here, e.g. from an EtherCAT
    // inclinometer terminal; the names below are placeholders for the machine's own I/O.
    fImuAlpha AT %I* : LREAL;       // deg
    fImuBeta  AT %I* : LREAL;       // deg
    bImuOk    AT %I* : BOOL;
END_VAR

Mover1.Update();
Mover2.Update();

// Wrenches: the environment is initialised once (no cyclic update of its object list), the scope data read each
// cycle. Check in TwinCAT Scope that the output force is in N and Nm before trusting the payload study.
IF NOT bXpuReady THEN
    IF fbXPlanarEnvironment.Init(TRUE) THEN
        fbXPlanarEnvironment.Init(FALSE);
        ipXpu := fbXPlanarEnvironment.XpuTcIo(1);
        bXpuReady := ipXpu <> 0;
    END_IF
ELSE
    FOR nMover := 1 TO 2 DO
        vForce := ipXpu.TcIoMover(aXpuMover[nMover]).ScopeAdr.GetOutputForce()^;
        aWrench[nMover, 1] := vForce.x; aWrench[nMover, 2] := vForce.y; aWrench[nMover, 3] := vForce.z;
        aWrench[nMover, 4] := vForce.a; aWrench[nMover, 5] := vForce.b; aWrench[nMover, 6] := vForce.c;
    END_FOR
END_IF
bWrenchValid := bXpuReady;

fbStream(Mover1 := Mover1, Mover2 := Mover2, aWrench := aWrench, bWrenchValid := bWrenchValid);

// IMU (optional): one sample per cycle into GVL_MagBot.stImu.
GVL_MagBot.stImu.fTime := GVL_MagBot.stStatus.fTime;
GVL_MagBot.stImu.aTilt[1] := fImuAlpha;
GVL_MagBot.stImu.aTilt[2] := fImuBeta;
GVL_MagBot.stImu.nSamples := GVL_MagBot.stImu.nSamples + 1;
GVL_MagBot.stImu.nValid := SEL(bImuOk, 0, 1);
END_PROGRAM
