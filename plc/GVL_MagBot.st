// GVL_MagBot: the data Python and the PLC share over ADS, and the program's constants (see CONTRACT.md).
// Python writes aSetpoints, nWriteCount, nHeartbeat, nCommand; the PLC writes stStatus and aStateLog.
// Changing anything here changes the contract: bump nContractVersion and PLC_CONTRACT_VERSION in
// src/magbot6d/backends/ads_config.py together.
{attribute 'qualified_only'}
VAR_GLOBAL CONSTANT
    cMovers                 : INT := 2;         // movers per ring row, all driven by one FB_MagBotStream (array bound
                                                // of the structs); a cell of K movers: K, and K indices in MAIN.aXpuMover
    cBufferSize             : UDINT := 1024;    // setpoints in the ring, a power of two (1 s at 1 ms); [ads] buffer_size
    cLogSize                : UDINT := 1024;    // executed cycles in the state log, a power of two; [ads] log_size
    cHeartbeatTimeoutCycles : UDINT := 200;     // no new heartbeat for this many cycles while streaming -> safe stop
    cRestVelocity           : LREAL := 0.01;    // mm/s, deg/s: documentation of FLAG_REST (Python sets the flag)
    cCycleTime              : LREAL := 0.001;   // s, the task's cycle time; [ads] cycle_time_ms
    cStopDecel              : LREAL := 5000.0;  // mm/s^2, coordinated stop ramp, x/y (as a vector) and z
    cStopDecelRot           : LREAL := 720.0;   // deg/s^2, the same for a, b, c
    cMaxRampTime            : LREAL := 2.0;     // s, longest stop ramp (a longer one means non-finite velocities)

    // The PLC's own setpoint check, the last line of defence behind Python's (which is tighter)
    cMaxVelocity            : LREAL := 2000.0;  // mm/s, the movers' x-y speed limit (MoverSpec.velocity_max)
    cMaxVelocityRot         : LREAL := 360.0;   // deg/s, the angle rate limit (MoverSpec.yaw_velocity_max)
    cLimitMargin            : LREAL := 1.5;     // factor on both in the checks below
    cStartToleranceLin      : LREAL := 2.0;     // mm, first setpoint of a stream vs the actual pose, per axis
    cStartToleranceRot      : LREAL := 1.0;     // deg, the same for a, b, c
    cFiniteLimit            : LREAL := 1.0E9;   // |value| below this counts as finite (NaN fails every comparison)
    cStartTimeoutCycles     : UDINT := 100;     // StartExternalSetpointGeneration not active on every mover by then
    cCommandModeExternal    : UDINT := 105;     // MCTOPLC.STD.CommandMode while external setpoint generation runs

    // nCommand values (written by Python)
    cCmdNone                : UDINT := 0;
    cCmdStream              : UDINT := 1;       // consume the buffer while it holds setpoints
    cCmdStop                : UDINT := 2;       // safe stop now (latched until cCmdReset)
    cCmdReset               : UDINT := 3;       // acknowledge faults, drop the buffer, go IDLE

    // stStatus.nState values
    cStateIdle              : UDINT := 0;       // no external setpoints; the driver holds the movers
    cStateStreaming         : UDINT := 1;       // one setpoint per cycle to SetExternalSetpoint
    cStateSafeStop          : UDINT := 2;       // at rest, external setpoints stopped; latched until cCmdReset
    cStateStopping          : UDINT := 3;       // coordinated stop ramp running, then cStateSafeStop
    cStateStarting          : UDINT := 4;       // StartExternalSetpointGeneration sent, waiting for every mover

    // stStatus.nFault bits
    cFaultStopRequest       : UDINT := 1;
    cFaultUnderrun          : UDINT := 2;
    cFaultHeartbeat         : UDINT := 4;
    cFaultSequence          : UDINT := 8;
    cFaultOverflow          : UDINT := 16;
    cFaultDriver            : UDINT := 32;      // driver error, a rejected or aborted command, a mover not enabled
    cFaultSetpoint          : UDINT := 64;      // the PLC's setpoint check refused a setpoint (non-finite, step)

    // ST_MagBotSetpoint.nFlags bits and ST_MagBotStatus.nFeatures bits
    cFlagRest               : UDINT := 1;       // movers at rest here: the buffer may run empty after it
    cFlagDetached           : UDINT := 2;       // movers without the MagBot here (docking); informational
    cFeatureWrench          : UDINT := 1;       // wrench fields are filled
END_VAR
VAR_GLOBAL
    nContractVersion        : UDINT := 3;       // read by Python and `magbot6d doctor`
    nMovers                 : UDINT := cMovers; // read by Python at connect: must be the cell's number of movers
    aSetpoints              : ARRAY [0..cBufferSize - 1] OF ST_MagBotSetpoint;  // slot = count MOD cBufferSize
    nWriteCount             : UDINT;            // setpoints written in total (Python owns it; wraps at 2^32)
    nHeartbeat              : UDINT;            // Python increments it while it streams
    nCommand                : UDINT;            // see cCmd*
    stStatus                : ST_MagBotStatus;  // written every cycle
    aStateLog               : ARRAY [0..cLogSize - 1] OF ST_MagBotState;     // slot = log count MOD cLogSize
    stImu                   : ST_MagBotImu;     // optional: platform tilt from an IMU (gear-ratio calibration)
END_VAR
