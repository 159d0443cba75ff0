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
END_VAR

Mover1.Update();
Mover2.Update();
fbStream(Mover1 := Mover1, Mover2 := Mover2, aWrench := aWrench, bWrenchValid := bWrenchValid);
END_PROGRAM
