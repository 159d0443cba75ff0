// FB_MagBotStream: consumes the setpoint ring one setpoint per PLC cycle and feeds the movers through external
// setpoint generation (TF5430, library Tc3_Mc3PlanarMotion: MC_PlanarMover.StartExternalSetpointGeneration,
// SetExternalSetpoint, StopExternalSetpointGeneration). Heartbeat watchdog, the PLC's own setpoint check, and a
// coordinated safe stop on underrun, lost heartbeat, bad sequence number, overflow, a refused setpoint, a driver
// error, a rejected or aborted command, or a stop request. Logs every executed setpoint into aStateLog.
//
// Rules this FB keeps by construction (CONTRACT.md, "The cycle"):
// * Once StartExternalSetpointGeneration has been called, every cycle sends exactly one setpoint to every mover
//   (M_Output), until the cycle that calls StopExternalSetpointGeneration, which sends one too: TF5430 requires a
//   setpoint in every cycle and the stop in the cycle of the last one, or each mover brakes on its own.
// * Every stop is a coupled ramp of all movers sent as setpoints (at least one sample; from rest a single hold
//   sample), then the stop in the cycle of its last sample. The linkage couples the movers, so they never brake
//   independently: from the last setpoint all keep their direction and share one ramp time T (no axis faster
//   than cStopDecel / cStopDecelRot): p(t) = p0 + v0 (t - t^2 / 2T), v(t) = v0 (1 - t/T).
// * The driver's replies are read every cycle: the command feedbacks are updated (their outputs change only
//   when updated), a mover that is not Enabled is not started, a rejected or aborted start never enters
//   STREAMING, a driver error (MCTOPLC.STD.ErrorCode) stops the stream.
//
// Call it once per cycle from the task that owns the movers (1 ms), BEFORE aMovers[i].Update() (MAIN does): the
// commands it gives leave in the same cycle. The Python emulator src/magbot6d/backends/plc_emulator.py
// (PlcEmulator._cycle) runs the same state machine, and the tests execute this file itself
// (magbot6d.plc.interpreter); keep the two in step.
FUNCTION_BLOCK FB_MagBotStream
VAR_IN_OUT
    aMovers         : ARRAY [1..GVL_MagBot.cMovers] OF MC_PlanarMover;     // [1] drives platform alpha, [2] beta
END_VAR
VAR_INPUT
    aWrench         : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;        // controller forces/torques, N, Nm
    bWrenchValid    : BOOL;                                                 // TRUE if aWrench is filled
END_VAR
VAR_OUTPUT
    bStreaming      : BOOL;
    bSafeStop       : BOOL;
    nDriverMover    : INT;                          // the mover whose driver reply stopped the stream (0: none)
    nDriverErrorId  : UDINT;                        // its feedback ErrorId or MCTOPLC.STD.ErrorCode
END_VAR
VAR
    nLastHeartbeat  : UDINT;
    nHeartbeatAge   : UDINT;                        // cycles since the heartbeat last changed
    nFill           : UDINT;                        // setpoints in the ring (UDINT: wraps like Python's counter)
    nSlot           : UDINT;
    nLogSlot        : UDINT;
    nSeqExpected    : UDINT;                        // nReadCount + 1 as a UDINT (wraps at 2^32 as nSeq does)
    nLastFlags      : UDINT := GVL_MagBot.cFlagRest;
    nStartCycles    : UDINT;
    bExternalActive : BOOL;                         // external setpoint generation requested: a setpoint is due
    bFirstSetpoint  : BOOL;                         // the next ring setpoint starts a stream (checked vs actual)
    bSend           : BOOL;                         // a setpoint goes to the movers in this cycle (aOut*)
    bStopAfterSend  : BOOL;                         // StopExternalSetpointGeneration after this cycle's setpoint
    bAllExternal    : BOOL;
    stOptions       : ST_ExternalSetpointGenerationOptions;    // mode Absolute (default)
    aStartFeedback  : ARRAY [1..GVL_MagBot.cMovers] OF MC_PlanarFeedback;
    aStopFeedback   : ARRAY [1..GVL_MagBot.cMovers] OF MC_PlanarFeedback;
    stSp            : ST_MagBotSetpoint;            // the ring setpoint of this cycle (a copy of its slot)
    aOutPos         : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;    // this cycle's setpoint, mm, deg
    aOutVel         : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;
    aOutAcc         : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;
    aLastPos        : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;    // last setpoint sent
    bSetpointSent   : BOOL;                         // a setpoint has been sent since the PLC started
    aLastVel        : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;
    aRampPos0       : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;    // stop ramp start
    aRampVel0       : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL;
    fRampTime       : LREAL;                        // T, s (0: a single hold sample)
    nRampCycles     : UDINT;                        // samples of the ramp, at least 1
    nRampStep       : UDINT;
    fT              : LREAL;
    fNorm           : LREAL;
    fCycles         : LREAL;
    vPos            : MoverVector;
    vVel            : MoverVector;
    vAcc            : MoverVector;
    i               : INT;
END_VAR

// ------------------------------------------------------------------ 1. this cycle's inputs
GVL_MagBot.stStatus.nCycle := GVL_MagBot.stStatus.nCycle + 1;
IF GVL_MagBot.nHeartbeat <> nLastHeartbeat THEN
    nLastHeartbeat := GVL_MagBot.nHeartbeat;
    nHeartbeatAge := 0;
ELSIF nHeartbeatAge < GVL_MagBot.cHeartbeatTimeoutCycles + 1 THEN
    nHeartbeatAge := nHeartbeatAge + 1;
END_IF
GVL_MagBot.stStatus.nHeartbeatEcho := GVL_MagBot.nHeartbeat;
nFill := GVL_MagBot.nWriteCount - GVL_MagBot.stStatus.nReadCount;   // into a UDINT: the fill across the wrap
bSend := FALSE;
bStopAfterSend := FALSE;

// ------------------------------------------------------------------ 2. the drivers' replies
// A feedback's outputs (Busy, Done, Error, Aborted, ErrorId) change only when it is updated.
FOR i := 1 TO GVL_MagBot.cMovers DO
    aStartFeedback[i].Update();
    aStopFeedback[i].Update();
END_FOR

// ------------------------------------------------------------------ 3. the state machine: this cycle's setpoint
IF GVL_MagBot.stStatus.nState = GVL_MagBot.cStateStopping THEN
    M_StopStep();                                           // commands wait until the ramp has ended
ELSIF GVL_MagBot.nCommand = GVL_MagBot.cCmdReset THEN
    IF bExternalActive THEN
        M_SafeStop(GVL_MagBot.cFaultStopRequest);           // a coupled ramp first; the reset is taken at rest
    ELSE
        GVL_MagBot.stStatus.nReadCount := GVL_MagBot.nWriteCount;
        GVL_MagBot.stStatus.nFault := 0;
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateIdle;
        nLastFlags := GVL_MagBot.cFlagRest;
        nDriverMover := 0;
        nDriverErrorId := 0;
    END_IF
ELSIF GVL_MagBot.nCommand = GVL_MagBot.cCmdStop AND GVL_MagBot.stStatus.nState <> GVL_MagBot.cStateSafeStop THEN
    M_SafeStop(GVL_MagBot.cFaultStopRequest);
ELSIF GVL_MagBot.stStatus.nState <> GVL_MagBot.cStateSafeStop AND nFill > GVL_MagBot.cBufferSize THEN
    M_SafeStop(GVL_MagBot.cFaultOverflow);
ELSIF GVL_MagBot.stStatus.nState = GVL_MagBot.cStateIdle THEN
    IF GVL_MagBot.nCommand = GVL_MagBot.cCmdStream AND nFill > 0 THEN
        M_Start();
    END_IF
ELSIF GVL_MagBot.stStatus.nState = GVL_MagBot.cStateStarting THEN
    M_StartStep();
ELSIF GVL_MagBot.stStatus.nState = GVL_MagBot.cStateStreaming THEN
    M_StreamStep();
END_IF

// ------------------------------------------------------------------ 4. the setpoint of this cycle, then the stop
IF bExternalActive AND NOT bSend THEN
    M_Hold();                                               // never a cycle without a setpoint (a safety net)
END_IF
M_Output();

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
METHOD PRIVATE M_Start
    // Start external setpoint generation on every mover, but only if every mover is Enabled and error-free
    // (a mover that is not would reject the start while the other one runs: one mover dragging the linkage).
    VAR
        i, j : INT;
    END_VAR
    FOR i := 1 TO GVL_MagBot.cMovers DO
        IF aMovers[i].MCTOPLC.STD.ErrorCode <> 0 THEN
            M_DriverFault(i, TO_UDINT(aMovers[i].MCTOPLC.STD.ErrorCode));
            RETURN;
        ELSIF aMovers[i].MCTOPLC.STD.State <> MC_PLANAR_STATE.Enabled THEN
            M_DriverFault(i, 0);
            RETURN;
        END_IF
    END_FOR
    FOR i := 1 TO GVL_MagBot.cMovers DO
        aMovers[i].StartExternalSetpointGeneration(aStartFeedback[i], stOptions);
        FOR j := 1 TO 6 DO
            aLastVel[i, j] := 0.0;
        END_FOR
    END_FOR
    M_ActualPose();                                         // hold where the movers are until every one is ready
    aLastPos := GVL_MagBot.stStatus.aAct;
    bExternalActive := TRUE;
    bFirstSetpoint := TRUE;
    nStartCycles := 0;
    nHeartbeatAge := 0;
    GVL_MagBot.stStatus.nState := GVL_MagBot.cStateStarting;
    M_Hold();
END_METHOD

METHOD PRIVATE M_StartStep
    // Wait until every mover runs external setpoint generation (holding them meanwhile); a rejected or aborted
    // start is a driver fault and never reaches STREAMING.
    VAR
        i : INT;
    END_VAR
    nStartCycles := nStartCycles + 1;
    bAllExternal := TRUE;
    FOR i := 1 TO GVL_MagBot.cMovers DO
        IF aStartFeedback[i].Error OR aStartFeedback[i].Aborted THEN
            M_DriverFault(i, aStartFeedback[i].ErrorId);
            RETURN;
        ELSIF aMovers[i].MCTOPLC.STD.ErrorCode <> 0 THEN
            M_DriverFault(i, TO_UDINT(aMovers[i].MCTOPLC.STD.ErrorCode));
            RETURN;
        END_IF
        bAllExternal := bAllExternal
                        AND TO_UDINT(aMovers[i].MCTOPLC.STD.CommandMode) = GVL_MagBot.cCommandModeExternal;
    END_FOR
    IF bAllExternal THEN
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateStreaming;
        M_StreamStep();                                     // the first ring setpoint goes out in this cycle
    ELSIF nStartCycles > GVL_MagBot.cStartTimeoutCycles THEN
        M_DriverFault(0, 0);
    ELSE
        M_Hold();
    END_IF
END_METHOD

METHOD PRIVATE M_StreamStep
    // One ring setpoint per cycle, checked; the stream ends in the cycle of its last setpoint if that is at rest.
    VAR
        i : INT;
    END_VAR
    FOR i := 1 TO GVL_MagBot.cMovers DO
        IF aStartFeedback[i].Error OR aStartFeedback[i].Aborted THEN
            M_DriverFault(i, aStartFeedback[i].ErrorId);
            RETURN;
        ELSIF aMovers[i].MCTOPLC.STD.ErrorCode <> 0 THEN
            M_DriverFault(i, TO_UDINT(aMovers[i].MCTOPLC.STD.ErrorCode));
            RETURN;
        END_IF
    END_FOR
    IF nHeartbeatAge > GVL_MagBot.cHeartbeatTimeoutCycles THEN
        M_SafeStop(GVL_MagBot.cFaultHeartbeat);
    ELSIF nFill > 0 THEN
        nSlot := GVL_MagBot.stStatus.nReadCount MOD GVL_MagBot.cBufferSize;
        stSp := GVL_MagBot.aSetpoints[nSlot];
        nSeqExpected := GVL_MagBot.stStatus.nReadCount + 1;
        IF stSp.nSeq <> nSeqExpected THEN
            M_SafeStop(GVL_MagBot.cFaultSequence);          // slot not (completely) written yet
        ELSIF NOT M_SetpointOk() THEN
            M_SafeStop(GVL_MagBot.cFaultSetpoint);          // ramp from the last good setpoint
        ELSE
            M_Take();
            IF (stSp.nFlags AND GVL_MagBot.cFlagRest) <> 0 AND nFill = 1 THEN
                bStopAfterSend := TRUE;                     // the motion ends at rest: hand the movers back
                GVL_MagBot.stStatus.nState := GVL_MagBot.cStateIdle;
            END_IF
        END_IF
    ELSIF (nLastFlags AND GVL_MagBot.cFlagRest) <> 0 THEN
        M_Hold();                                           // at rest and empty: hold once and end with it
        bStopAfterSend := TRUE;
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateIdle;
    ELSE
        M_SafeStop(GVL_MagBot.cFaultUnderrun);              // empty while moving
    END_IF
END_METHOD

METHOD PRIVATE M_SetpointOk : BOOL
    // The PLC's check of stSp, the last line of defence if Python or the network misbehaves: every value finite,
    // velocities within the movers' limits, and no step beyond what they allow in one cycle, from the last
    // setpoint sent or, for the first setpoint of a stream, from the actual pose (cLimitMargin on each).
    VAR
        fRef   : LREAL;
        fStep  : LREAL;
        fLimit : LREAL;
        i, j   : INT;
    END_VAR
    M_SetpointOk := stSp.fTime > -GVL_MagBot.cFiniteLimit AND stSp.fTime < GVL_MagBot.cFiniteLimit;
    FOR i := 1 TO GVL_MagBot.cMovers DO
        FOR j := 1 TO 6 DO
            // NaN fails every comparison, so each of these is FALSE for NaN and for +-infinity
            M_SetpointOk := M_SetpointOk
                AND stSp.aPos[i, j] > -GVL_MagBot.cFiniteLimit AND stSp.aPos[i, j] < GVL_MagBot.cFiniteLimit
                AND stSp.aVel[i, j] > -GVL_MagBot.cFiniteLimit AND stSp.aVel[i, j] < GVL_MagBot.cFiniteLimit
                AND stSp.aAcc[i, j] > -GVL_MagBot.cFiniteLimit AND stSp.aAcc[i, j] < GVL_MagBot.cFiniteLimit;
        END_FOR
    END_FOR
    IF NOT M_SetpointOk THEN
        RETURN;
    END_IF
    FOR i := 1 TO GVL_MagBot.cMovers DO
        fNorm := SQRT(stSp.aVel[i, 1] * stSp.aVel[i, 1] + stSp.aVel[i, 2] * stSp.aVel[i, 2]);
        M_SetpointOk := M_SetpointOk AND fNorm <= GVL_MagBot.cMaxVelocity * GVL_MagBot.cLimitMargin
            AND ABS(stSp.aVel[i, 3]) <= GVL_MagBot.cMaxVelocity * GVL_MagBot.cLimitMargin;
        FOR j := 4 TO 6 DO
            M_SetpointOk := M_SetpointOk
                AND ABS(stSp.aVel[i, j]) <= GVL_MagBot.cMaxVelocityRot * GVL_MagBot.cLimitMargin;
        END_FOR
        FOR j := 1 TO 6 DO
            IF bFirstSetpoint THEN
                fRef := GVL_MagBot.stStatus.aAct[i, j];
            ELSE
                fRef := aLastPos[i, j];
            END_IF
            fStep := ABS(stSp.aPos[i, j] - fRef);
            IF j <= 3 THEN
                fLimit := GVL_MagBot.cMaxVelocity * GVL_MagBot.cCycleTime * GVL_MagBot.cLimitMargin;
                IF bFirstSetpoint THEN
                    fLimit := fLimit + GVL_MagBot.cStartToleranceLin;
                END_IF
            ELSE
                fLimit := GVL_MagBot.cMaxVelocityRot * GVL_MagBot.cCycleTime * GVL_MagBot.cLimitMargin;
                IF bFirstSetpoint THEN
                    fLimit := fLimit + GVL_MagBot.cStartToleranceRot;
                END_IF
            END_IF
            M_SetpointOk := M_SetpointOk AND fStep <= fLimit;
        END_FOR
    END_FOR
END_METHOD

METHOD PRIVATE M_Take
    // stSp is this cycle's setpoint: consume it and log the cycle.
    aOutPos := stSp.aPos;
    aOutVel := stSp.aVel;
    aOutAcc := stSp.aAcc;
    bSend := TRUE;
    bFirstSetpoint := FALSE;
    nLastFlags := stSp.nFlags;
    GVL_MagBot.stStatus.fTime := stSp.fTime;
    GVL_MagBot.stStatus.nReadCount := GVL_MagBot.stStatus.nReadCount + 1;
    M_UpdateStatus();                                       // actual poses of this cycle
    nLogSlot := GVL_MagBot.stStatus.nLogCount MOD GVL_MagBot.cLogSize;
    GVL_MagBot.aStateLog[nLogSlot].fTime := stSp.fTime;
    GVL_MagBot.aStateLog[nLogSlot].aAct := GVL_MagBot.stStatus.aAct;
    GVL_MagBot.aStateLog[nLogSlot].aSet := stSp.aPos;
    GVL_MagBot.aStateLog[nLogSlot].aWrench := GVL_MagBot.stStatus.aWrench;
    GVL_MagBot.aStateLog[nLogSlot].nCycle := GVL_MagBot.stStatus.nCycle;
    GVL_MagBot.aStateLog[nLogSlot].nSeq := stSp.nSeq;
    GVL_MagBot.stStatus.nLogCount := GVL_MagBot.stStatus.nLogCount + 1;  // publish the entry last
END_METHOD

METHOD PRIVATE M_Hold
    // This cycle's setpoint: the last one sent, at rest.
    VAR
        i, j : INT;
    END_VAR
    aOutPos := aLastPos;
    FOR i := 1 TO GVL_MagBot.cMovers DO
        FOR j := 1 TO 6 DO
            aOutVel[i, j] := 0.0;
            aOutAcc[i, j] := 0.0;
        END_FOR
    END_FOR
    bSend := TRUE;
END_METHOD

METHOD PRIVATE M_DriverFault
    // A driver reply stopped the stream: remember which mover and code, then the coordinated stop.
    VAR_INPUT
        nMover : INT;
        nErrorId : UDINT;
    END_VAR
    IF nDriverMover = 0 THEN
        nDriverMover := nMover;
        nDriverErrorId := nErrorId;
    END_IF
    M_SafeStop(GVL_MagBot.cFaultDriver);
END_METHOD

METHOD PRIVATE M_SafeStop
    // Enter the safe stop: the coordinated ramp (STOPPING) if external setpoint generation runs, else SAFE_STOP.
    VAR_INPUT
        nFault : UDINT;
    END_VAR
    GVL_MagBot.stStatus.nFault := GVL_MagBot.stStatus.nFault OR nFault;
    IF (nFault AND GVL_MagBot.cFaultUnderrun) <> 0 THEN
        GVL_MagBot.stStatus.nUnderruns := GVL_MagBot.stStatus.nUnderruns + 1;
    END_IF
    IF bExternalActive THEN
        M_PlanStop();
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateStopping;
        M_StopStep();                                       // the first ramp sample goes out in this cycle
    ELSE
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateSafeStop;
    END_IF
END_METHOD

METHOD PRIVATE M_PlanStop
    // One ramp time T for all movers and axes (python: plc_emulator.stop_ramp); at least one sample.
    VAR
        i, j : INT;
    END_VAR
    aRampPos0 := aLastPos;
    aRampVel0 := aLastVel;
    fRampTime := 0.0;
    FOR i := 1 TO GVL_MagBot.cMovers DO
        fNorm := SQRT(aLastVel[i, 1] * aLastVel[i, 1] + aLastVel[i, 2] * aLastVel[i, 2]);
        fRampTime := MAX(fRampTime, fNorm / GVL_MagBot.cStopDecel, ABS(aLastVel[i, 3]) / GVL_MagBot.cStopDecel);
        FOR j := 4 TO 6 DO
            fRampTime := MAX(fRampTime, ABS(aLastVel[i, j]) / GVL_MagBot.cStopDecelRot);
        END_FOR
    END_FOR
    IF NOT (fRampTime >= 0.0 AND fRampTime <= GVL_MagBot.cMaxRampTime) THEN
        // not finite (cannot happen after the setpoint check): hold where the last setpoint was
        fRampTime := 0.0;
        FOR i := 1 TO GVL_MagBot.cMovers DO
            FOR j := 1 TO 6 DO
                aRampVel0[i, j] := 0.0;
            END_FOR
        END_FOR
    END_IF
    nRampCycles := 1;
    IF fRampTime > 0.0 THEN
        fCycles := fRampTime / GVL_MagBot.cCycleTime;       // finite and at most cMaxRampTime / cCycleTime here
        nRampCycles := LREAL_TO_UDINT(fCycles);             // rounds; make it the ceiling
        IF UDINT_TO_LREAL(nRampCycles) * GVL_MagBot.cCycleTime < fRampTime - 1.0E-9 THEN
            nRampCycles := nRampCycles + 1;
        END_IF
        IF nRampCycles < 1 THEN
            nRampCycles := 1;
        END_IF
    END_IF
    nRampStep := 0;
END_METHOD

METHOD PRIVATE M_StopStep
    // One cycle of the stop ramp; its last sample and StopExternalSetpointGeneration share a cycle.
    VAR
        i, j : INT;
    END_VAR
    IF nRampStep < nRampCycles THEN
        nRampStep := nRampStep + 1;
        IF fRampTime > 0.0 THEN
            fT := MIN(UDINT_TO_LREAL(nRampStep) * GVL_MagBot.cCycleTime, fRampTime);
            FOR i := 1 TO GVL_MagBot.cMovers DO
                FOR j := 1 TO 6 DO
                    // ramp begin (tests/test_ads_plc_st.py evaluates these three against plc_emulator.stop_ramp)
                    aOutPos[i, j] := aRampPos0[i, j] + aRampVel0[i, j] * (fT - fT * fT / (2.0 * fRampTime));
                    aOutVel[i, j] := aRampVel0[i, j] * (1.0 - fT / fRampTime);
                    aOutAcc[i, j] := -aRampVel0[i, j] / fRampTime;
                    // ramp end
                    IF nRampStep = nRampCycles THEN
                        aOutAcc[i, j] := 0.0;
                    END_IF
                END_FOR
            END_FOR
            bSend := TRUE;
        ELSE
            M_Hold();                                       // from rest: one hold sample
        END_IF
    END_IF
    IF nRampStep >= nRampCycles THEN
        bStopAfterSend := TRUE;
        GVL_MagBot.stStatus.nState := GVL_MagBot.cStateSafeStop;
    END_IF
END_METHOD

METHOD PRIVATE M_Output
    // The only place that talks to the movers' setpoint interface: this cycle's setpoint to every mover, then,
    // if this is the last one, StopExternalSetpointGeneration in the same cycle (TF5430: "called after last
    // SetExternalSetpoint (in the same PLC cycle)").
    VAR
        i : INT;
    END_VAR
    IF bSend THEN
        FOR i := 1 TO GVL_MagBot.cMovers DO
            vPos.x := aOutPos[i, 1]; vPos.y := aOutPos[i, 2]; vPos.z := aOutPos[i, 3];
            vPos.a := aOutPos[i, 4]; vPos.b := aOutPos[i, 5]; vPos.c := aOutPos[i, 6];
            vVel.x := aOutVel[i, 1]; vVel.y := aOutVel[i, 2]; vVel.z := aOutVel[i, 3];
            vVel.a := aOutVel[i, 4]; vVel.b := aOutVel[i, 5]; vVel.c := aOutVel[i, 6];
            vAcc.x := aOutAcc[i, 1]; vAcc.y := aOutAcc[i, 2]; vAcc.z := aOutAcc[i, 3];
            vAcc.a := aOutAcc[i, 4]; vAcc.b := aOutAcc[i, 5]; vAcc.c := aOutAcc[i, 6];
            aMovers[i].SetExternalSetpoint(vPos, vVel, vAcc);
        END_FOR
        aLastPos := aOutPos;
        aLastVel := aOutVel;
        GVL_MagBot.stStatus.aSet := aOutPos;
        bSetpointSent := TRUE;
    END_IF
    IF bStopAfterSend AND bExternalActive THEN
        FOR i := 1 TO GVL_MagBot.cMovers DO
            aMovers[i].StopExternalSetpointGeneration(aStopFeedback[i]);
        END_FOR
        bExternalActive := FALSE;
    END_IF
END_METHOD

METHOD PRIVATE M_ActualPose
    // Actual poses from the driver (MCTOPLC.ACT.ActPos, as of the movers' last Update), mm and deg.
    VAR
        i : INT;
    END_VAR
    FOR i := 1 TO GVL_MagBot.cMovers DO
        GVL_MagBot.stStatus.aAct[i, 1] := aMovers[i].MCTOPLC.ACT.ActPos.x;
        GVL_MagBot.stStatus.aAct[i, 2] := aMovers[i].MCTOPLC.ACT.ActPos.y;
        GVL_MagBot.stStatus.aAct[i, 3] := aMovers[i].MCTOPLC.ACT.ActPos.z;
        GVL_MagBot.stStatus.aAct[i, 4] := aMovers[i].MCTOPLC.ACT.ActPos.a;
        GVL_MagBot.stStatus.aAct[i, 5] := aMovers[i].MCTOPLC.ACT.ActPos.b;
        GVL_MagBot.stStatus.aAct[i, 6] := aMovers[i].MCTOPLC.ACT.ActPos.c;
    END_FOR
END_METHOD

METHOD PRIVATE M_UpdateStatus
    // Actual poses and, if the project maps them, the controllers' wrenches.
    M_ActualPose();
    IF NOT bSetpointSent THEN
        // Nothing commanded yet: the movers hold where they stand (a client plans its first move from aSet).
        GVL_MagBot.stStatus.aSet := GVL_MagBot.stStatus.aAct;
    END_IF
    IF bWrenchValid THEN
        GVL_MagBot.stStatus.aWrench := aWrench;
        GVL_MagBot.stStatus.nFeatures := GVL_MagBot.stStatus.nFeatures OR GVL_MagBot.cFeatureWrench;
    ELSE
        GVL_MagBot.stStatus.nFeatures := GVL_MagBot.stStatus.nFeatures AND NOT GVL_MagBot.cFeatureWrench;
    END_IF
END_METHOD
