// FB_MagBotStream: consumes the setpoint ring one setpoint per PLC cycle and feeds both XPlanar movers through
// external setpoint generation (TF5430 Tc3_XPlanar: MC_PlanarMover.StartExternalSetpointGeneration,
// SetExternalSetpoint, StopExternalSetpointGeneration). Heartbeat watchdog, safe stop on underrun, lost heartbeat,
// bad sequence number, overflow, driver error or a stop request. Logs every executed cycle into aStateLog.
//
// Safe stop: the two movers are coupled by the linkage, so they are not left to brake independently. From the last
// setpoint both keep their direction and decelerate over one shared ramp time T (no axis faster than cStopDecel /
// cStopDecelRot): p(t) = p0 + v0 (t - t^2 / 2T), v(t) = v0 (1 - t/T). After the ramp (state STOPPING) external
// setpoint generation ends at rest (SAFE_STOP). On a driver error there is no ramp: the driver stops at once.
//
// Call it once per cycle from the task that owns the movers (1 ms), AFTER Mover1.Update() and Mover2.Update().
// The Python emulator src/magbot6d/backends/plc_emulator.py (PlcEmulator._cycle) runs the same state machine;
// keep the two in step.
FUNCTION_BLOCK FB_MagBotStream
VAR_IN_OUT
    Mover1          : MC_PlanarMover;               // drives platform alpha (SPEC.md: mover 1 is coupled to alpha)
    Mover2          : MC_PlanarMover;               // drives platform beta
END_VAR
VAR_INPUT
    aWrench         : ARRAY [1..2, 1..6] OF LREAL;  // controller forces/torques, N, Nm, if the project maps them
    bWrenchValid    : BOOL;                         // TRUE if aWrench is filled (sets cFeatureWrench)
END_VAR
VAR_OUTPUT
    bStreaming      : BOOL;
    bSafeStop       : BOOL;
END_VAR
VAR
    nLastHeartbeat  : UDINT;
    nHeartbeatAge   : UDINT;                        // cycles since the heartbeat last changed
    nFill           : UDINT;
    nSlot           : UDINT;
    nLogSlot        : UDINT;
    nLastFlags      : UDINT := GVL_MagBot.cFlagRest;
    bExternalActive : BOOL;                         // external setpoint generation is running on both movers
    stOptions       : ST_ExternalSetpointGenerationOptions; // mode Absolute (default)
    fbFeedback1     : MC_PlanarFeedback;
    fbFeedback2     : MC_PlanarFeedback;
    stSp            : ST_MagBotSetpoint;            // the setpoint of this cycle (a copy of its slot)
    aLastPos        : ARRAY [1..2, 1..6] OF LREAL;  // last position sent, mm, deg
    aLastVel        : ARRAY [1..2, 1..6] OF LREAL;  // last velocity sent
    aRampPos0       : ARRAY [1..2, 1..6] OF LREAL;  // stop ramp start
    aRampVel0       : ARRAY [1..2, 1..6] OF LREAL;
    fRampTime       : LREAL;                        // T, s
    nRampCycles     : UDINT;
    nRampStep       : UDINT;
    fT              : LREAL;
    fNorm           : LREAL;
    vPos            : MoverVector;
    vVel            : MoverVector;
    vAcc            : MoverVector;
    i               : INT;
    j               : INT;
END_VAR

// ------------------------------------------------------------------ every cycle
GVL_MagBot.stStatus.nCycle := GVL_MagBot.stStatus.nCycle + 1;
IF GVL_MagBot.nHeartbeat <> nLastHeartbeat THEN
    nLastHeartbeat := GVL_MagBot.nHeartbeat;
    nHeartbeatAge := 0;
ELSE
    nHeartbeatAge := nHeartbeatAge + 1;
END_IF
GVL_MagBot.stStatus.nHeartbeatEcho := GVL_MagBot.nHeartbeat;
nFill := GVL_MagBot.nWriteCount - GVL_MagBot.stStatus.nReadCount;   // UDINT arithmetic wraps like Python's mod 2^32

IF GVL_MagBot.stStatus.nState = GVL_MagBot.cStateStopping THEN
    M_StopStep();                                          // commands wait until the movers are at rest
ELSIF GVL_MagBot.nCommand = GVL_MagBot.cCmdReset THEN
    IF bExternalActive THEN
        M_StopExternal();
    END_IF
    GVL_MagBot.stStatus.nReadCount := GVL_MagBot.nWriteCount;
    GVL_MagBot.stStatus.nFault := 0;
    GVL_MagBot.stStatus.nState := GVL_MagBot.cStateIdle;
    nLastFlags := GVL_MagBot.cFlagRest;
ELSE
    IF GVL_MagBot.nCommand = GVL_MagBot.cCmdStop AND GVL_MagBot.stStatus.nState <> GVL_MagBot.cStateSafeStop THEN
        M_SafeStop(GVL_MagBot.cFaultStopRequest);
    ELSIF GVL_MagBot.stStatus.nState <> GVL_MagBot.cStateSafeStop AND nFill > GVL_MagBot.cBufferSize THEN
        M_SafeStop(GVL_MagBot.cFaultOverflow);
    ELSIF GVL_MagBot.stStatus.nState = GVL_MagBot.cStateIdle AND GVL_MagBot.nCommand = GVL_MagBot.cCmdStream
            AND nFill > 0 THEN
        Mover1.StartExternalSetpointGeneration(fbFeedback1, stOptions);
        Mover2.StartExternalSetpointGeneration(fbFeedback2, stOptions);
        bExternalActive := TRUE;
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateStreaming;
        nHeartbeatAge := 0;
    END_IF

    IF GVL_MagBot.stStatus.nState = GVL_MagBot.cStateStreaming THEN
        IF Mover1.MCTOPLC.STD.ErrorCode <> 0 OR Mover2.MCTOPLC.STD.ErrorCode <> 0 THEN
            M_SafeStop(GVL_MagBot.cFaultDriver);
        ELSIF nHeartbeatAge > GVL_MagBot.cHeartbeatTimeoutCycles THEN
            M_SafeStop(GVL_MagBot.cFaultHeartbeat);
        ELSIF nFill > 0 THEN
            nSlot := GVL_MagBot.stStatus.nReadCount MOD GVL_MagBot.cBufferSize;
            stSp := GVL_MagBot.aSetpoints[nSlot];
            IF stSp.nSeq <> GVL_MagBot.stStatus.nReadCount + 1 THEN
                M_SafeStop(GVL_MagBot.cFaultSequence);     // slot not (completely) written yet
            ELSE
                M_Send(stSp);
                GVL_MagBot.stStatus.nReadCount := GVL_MagBot.stStatus.nReadCount + 1;
            END_IF
        ELSIF (nLastFlags AND GVL_MagBot.cFlagRest) <> 0 THEN
            M_StopExternal();                              // the motion ended at rest: hand the movers back
            GVL_MagBot.stStatus.nState := GVL_MagBot.cStateIdle;
        ELSE
            M_SafeStop(GVL_MagBot.cFaultUnderrun);         // empty while moving
        END_IF
    END_IF
END_IF

IF GVL_MagBot.stStatus.nState = GVL_MagBot.cStateSafeStop
        OR GVL_MagBot.stStatus.nState = GVL_MagBot.cStateStopping THEN
    GVL_MagBot.stStatus.nReadCount := GVL_MagBot.nWriteCount;   // drop whatever Python queued
END_IF
M_UpdateStatus();
bStreaming := GVL_MagBot.stStatus.nState = GVL_MagBot.cStateStreaming;
bSafeStop := GVL_MagBot.stStatus.nState = GVL_MagBot.cStateSafeStop
             OR GVL_MagBot.stStatus.nState = GVL_MagBot.cStateStopping;
END_FUNCTION_BLOCK

// ------------------------------------------------------------------ methods
METHOD PRIVATE M_Send
VAR_INPUT
    stSetpoint : ST_MagBotSetpoint;
END_VAR
    M_ToVectors(stSetpoint, 1);
    Mover1.SetExternalSetpoint(vPos, vVel, vAcc);
    M_ToVectors(stSetpoint, 2);
    Mover2.SetExternalSetpoint(vPos, vVel, vAcc);
    aLastPos := stSetpoint.aPos;
    aLastVel := stSetpoint.aVel;
    nLastFlags := stSetpoint.nFlags;
    GVL_MagBot.stStatus.fTime := stSetpoint.fTime;
    GVL_MagBot.stStatus.aSet := stSetpoint.aPos;
    M_UpdateStatus();                                      // actual poses of this cycle
    nLogSlot := GVL_MagBot.stStatus.nLogCount MOD GVL_MagBot.cLogSize;
    GVL_MagBot.aStateLog[nLogSlot].fTime := stSetpoint.fTime;
    GVL_MagBot.aStateLog[nLogSlot].aAct := GVL_MagBot.stStatus.aAct;
    GVL_MagBot.aStateLog[nLogSlot].aSet := stSetpoint.aPos;
    GVL_MagBot.aStateLog[nLogSlot].aWrench := GVL_MagBot.stStatus.aWrench;
    GVL_MagBot.aStateLog[nLogSlot].nCycle := GVL_MagBot.stStatus.nCycle;
    GVL_MagBot.aStateLog[nLogSlot].nSeq := stSetpoint.nSeq;
    GVL_MagBot.stStatus.nLogCount := GVL_MagBot.stStatus.nLogCount + 1;  // publish the entry last
END_METHOD

METHOD PRIVATE M_ToVectors
VAR_INPUT
    stSetpoint : ST_MagBotSetpoint;
    nMover     : INT;
END_VAR
    vPos.x := stSetpoint.aPos[nMover, 1]; vPos.y := stSetpoint.aPos[nMover, 2]; vPos.z := stSetpoint.aPos[nMover, 3];
    vPos.a := stSetpoint.aPos[nMover, 4]; vPos.b := stSetpoint.aPos[nMover, 5]; vPos.c := stSetpoint.aPos[nMover, 6];
    vVel.x := stSetpoint.aVel[nMover, 1]; vVel.y := stSetpoint.aVel[nMover, 2]; vVel.z := stSetpoint.aVel[nMover, 3];
    vVel.a := stSetpoint.aVel[nMover, 4]; vVel.b := stSetpoint.aVel[nMover, 5]; vVel.c := stSetpoint.aVel[nMover, 6];
    vAcc.x := stSetpoint.aAcc[nMover, 1]; vAcc.y := stSetpoint.aAcc[nMover, 2]; vAcc.z := stSetpoint.aAcc[nMover, 3];
    vAcc.a := stSetpoint.aAcc[nMover, 4]; vAcc.b := stSetpoint.aAcc[nMover, 5]; vAcc.c := stSetpoint.aAcc[nMover, 6];
END_METHOD

METHOD PRIVATE M_SafeStop
VAR_INPUT
    nFault : UDINT;
END_VAR
    GVL_MagBot.stStatus.nFault := GVL_MagBot.stStatus.nFault OR nFault;
    IF (nFault AND GVL_MagBot.cFaultUnderrun) <> 0 THEN
        GVL_MagBot.stStatus.nUnderruns := GVL_MagBot.stStatus.nUnderruns + 1;
    END_IF
    IF bExternalActive AND (nFault AND GVL_MagBot.cFaultDriver) = 0 THEN
        M_PlanStop();
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateStopping;
        M_StopStep();                                      // the first ramp sample goes out in this cycle
    ELSE
        IF bExternalActive THEN
            M_StopExternal();
        END_IF
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateSafeStop;
    END_IF
END_METHOD

METHOD PRIVATE M_PlanStop
    // One ramp time T for both movers and all axes (python: plc_emulator.stop_ramp).
    aRampPos0 := aLastPos;
    aRampVel0 := aLastVel;
    fRampTime := 0.0;
    FOR i := 1 TO 2 DO
        fNorm := SQRT(aLastVel[i, 1] * aLastVel[i, 1] + aLastVel[i, 2] * aLastVel[i, 2]);
        fRampTime := MAX(fRampTime, fNorm / GVL_MagBot.cStopDecel, ABS(aLastVel[i, 3]) / GVL_MagBot.cStopDecel);
        FOR j := 4 TO 6 DO
            fRampTime := MAX(fRampTime, ABS(aLastVel[i, j]) / GVL_MagBot.cStopDecelRot);
        END_FOR
    END_FOR
    nRampCycles := 0;
    IF fRampTime > 0.0 THEN
        nRampCycles := LREAL_TO_UDINT(fRampTime / GVL_MagBot.cCycleTime + 0.4999);   // ceil
        IF nRampCycles < 1 THEN
            nRampCycles := 1;
        END_IF
    END_IF
    nRampStep := 0;
END_METHOD

METHOD PRIVATE M_StopStep
    // One cycle of the stop ramp; the last sample and StopExternalSetpointGeneration share a cycle.
    IF nRampStep < nRampCycles THEN
        nRampStep := nRampStep + 1;
        fT := MIN(UDINT_TO_LREAL(nRampStep) * GVL_MagBot.cCycleTime, fRampTime);
        FOR i := 1 TO 2 DO
            FOR j := 1 TO 6 DO
                // ramp begin (tests/test_ads_plc_st.py evaluates these three against plc_emulator.stop_ramp)
                stSp.aPos[i, j] := aRampPos0[i, j] + aRampVel0[i, j] * (fT - fT * fT / (2.0 * fRampTime));
                stSp.aVel[i, j] := aRampVel0[i, j] * (1.0 - fT / fRampTime);
                stSp.aAcc[i, j] := -aRampVel0[i, j] / fRampTime;
                // ramp end
                IF nRampStep = nRampCycles THEN
                    stSp.aAcc[i, j] := 0.0;
                END_IF
            END_FOR
        END_FOR
        M_ToVectors(stSp, 1);
        Mover1.SetExternalSetpoint(vPos, vVel, vAcc);
        M_ToVectors(stSp, 2);
        Mover2.SetExternalSetpoint(vPos, vVel, vAcc);
        aLastPos := stSp.aPos;
        aLastVel := stSp.aVel;
        GVL_MagBot.stStatus.aSet := stSp.aPos;
    END_IF
    IF nRampStep >= nRampCycles THEN
        M_StopExternal();
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateSafeStop;
    END_IF
END_METHOD

METHOD PRIVATE M_StopExternal
    // TF5430: "Ends the external setpoint generation, called after last SetExternalSetpoint (in the same PLC
    // cycle)". After a stop ramp the movers are at rest here; on a driver error the driver stops them itself.
    Mover1.StopExternalSetpointGeneration(fbFeedback1);
    Mover2.StopExternalSetpointGeneration(fbFeedback2);
    bExternalActive := FALSE;
END_METHOD

METHOD PRIVATE M_UpdateStatus
    // Actual poses from the driver (MCTOPLC.ACT), mm and deg.
    M_FromVector(Mover1.MCTOPLC.ACT.ActPos, 1);
    M_FromVector(Mover2.MCTOPLC.ACT.ActPos, 2);
    IF bWrenchValid THEN
        GVL_MagBot.stStatus.aWrench := aWrench;
        GVL_MagBot.stStatus.nFeatures := GVL_MagBot.stStatus.nFeatures OR GVL_MagBot.cFeatureWrench;
    ELSE
        GVL_MagBot.stStatus.nFeatures := GVL_MagBot.stStatus.nFeatures AND NOT GVL_MagBot.cFeatureWrench;
    END_IF
END_METHOD

METHOD PRIVATE M_FromVector
VAR_INPUT
    v      : MoverVector;
    nMover : INT;
END_VAR
    GVL_MagBot.stStatus.aAct[nMover, 1] := v.x; GVL_MagBot.stStatus.aAct[nMover, 2] := v.y;
    GVL_MagBot.stStatus.aAct[nMover, 3] := v.z; GVL_MagBot.stStatus.aAct[nMover, 4] := v.a;
    GVL_MagBot.stStatus.aAct[nMover, 5] := v.b; GVL_MagBot.stStatus.aAct[nMover, 6] := v.c;
END_METHOD
