// Data types of the magbot6d PLC contract (see CONTRACT.md).
// Layout rule: 8-byte fields first, then an even number of 4-byte fields, so no pack mode adds padding.
// ARRAY [1..2, 1..6]: first index mover (1, 2), second axis (x, y, z, a, b, c); the last index varies fastest.
// Units: positions mm and deg, velocities mm/s and deg/s, accelerations mm/s^2 and deg/s^2, wrenches N and Nm.

TYPE ST_MagBotSetpoint :
STRUCT
    fTime   : LREAL;                            // planned time of this setpoint, s
    aPos    : ARRAY [1..2, 1..6] OF LREAL;      // mm, deg
    aVel    : ARRAY [1..2, 1..6] OF LREAL;      // mm/s, deg/s (feed-forward)
    aAcc    : ARRAY [1..2, 1..6] OF LREAL;      // mm/s^2, deg/s^2 (feed-forward)
    nSeq    : UDINT;                            // running number: the n-th setpoint written carries n (mod 2^32)
    nFlags  : UDINT;                            // cFlagRest, cFlagDetached
END_STRUCT
END_TYPE

TYPE ST_MagBotState :
STRUCT
    fTime   : LREAL;                            // planned time of the executed setpoint, s
    aAct    : ARRAY [1..2, 1..6] OF LREAL;      // actual mover poses, mm, deg
    aSet    : ARRAY [1..2, 1..6] OF LREAL;      // executed setpoint, mm, deg
    aWrench : ARRAY [1..2, 1..6] OF LREAL;      // controller forces and torques, N, Nm (if cFeatureWrench)
    nCycle  : UDINT;                            // PLC cycle counter
    nSeq    : UDINT;                            // nSeq of the executed setpoint
END_STRUCT
END_TYPE

TYPE ST_MagBotStatus :
STRUCT
    fTime       : LREAL;                        // planned time of the last executed setpoint, s
    aAct        : ARRAY [1..2, 1..6] OF LREAL;  // actual mover poses now, mm, deg
    aSet        : ARRAY [1..2, 1..6] OF LREAL;  // last setpoint sent, mm, deg
    aWrench     : ARRAY [1..2, 1..6] OF LREAL;  // N, Nm
    nCycle      : UDINT;                        // +1 every PLC cycle (Python's watchdog)
    nReadCount  : UDINT;                        // setpoints consumed in total (PLC owns it)
    nLogCount   : UDINT;                        // states logged in total
    nState      : UDINT;                        // cState*
    nFault      : UDINT;                        // cFault* bits, latched until cCmdReset
    nUnderruns  : UDINT;                        // underruns since start
    nHeartbeatEcho : UDINT;                     // last heartbeat seen
    nFeatures   : UDINT;                        // cFeature* bits
END_STRUCT
END_TYPE

// Optional ([ads.symbols] imu): the platform tilt from an IMU wired to the PLC, for the gear-ratio calibration
// (experiment gear-calibration --backend ads). Fill it every cycle from the IMU's process data (see MAIN.st).
TYPE ST_MagBotImu :
STRUCT
    fTime       : LREAL;                        // PLC time of the newest sample, s
    aTilt       : ARRAY [1..2] OF LREAL;        // platform alpha, beta as the IMU reads them, deg
    nSamples    : UDINT;                        // +1 per new sample (Python refuses stale readings)
    nValid      : UDINT;                        // 1 while the IMU is healthy, else 0
END_STRUCT
END_TYPE
