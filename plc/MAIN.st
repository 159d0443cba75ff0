// MAIN: a minimal program around FB_MagBotStream. Task: 1 ms, the same task as the XPlanar movers' PLC interface.
// Enabling the movers, moving them to the MagBot's start pose and the environment setup are left to the
// machine's own program (see docs/hardware.md); this only shows the per-cycle calls.
PROGRAM MAIN
VAR
    Mover1      : MC_PlanarMover;   // linked to the mover that carries the alpha drive
    Mover2      : MC_PlanarMover;   // linked to the mover that carries the beta drive
    fbStream    : FB_MagBotStream;
    aWrench     : ARRAY [1..2, 1..6] OF LREAL;  // fill from the driver's scope data if mapped, else leave 0
    bWrenchValid: BOOL := FALSE;
    // Optional IMU on the platform (gear-ratio calibration): map its process data here, e.g. from an EtherCAT
    // inclinometer terminal; the names below are placeholders for the machine's own I/O.
    fImuAlpha AT %I* : LREAL;       // deg
    fImuBeta  AT %I* : LREAL;       // deg
    bImuOk    AT %I* : BOOL;
END_VAR

Mover1.Update();
Mover2.Update();
fbStream(Mover1 := Mover1, Mover2 := Mover2, aWrench := aWrench, bWrenchValid := bWrenchValid);

// IMU (optional): one sample per cycle into GVL_MagBot.stImu.
GVL_MagBot.stImu.fTime := GVL_MagBot.stStatus.fTime;
GVL_MagBot.stImu.aTilt[1] := fImuAlpha;
GVL_MagBot.stImu.aTilt[2] := fImuBeta;
GVL_MagBot.stImu.nSamples := GVL_MagBot.stImu.nSamples + 1;
GVL_MagBot.stImu.nValid := SEL(bImuOk, 0, 1);
END_PROGRAM
