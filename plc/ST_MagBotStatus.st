// ST_MagBotStatus: the PLC's live status GVL_MagBot.stStatus, written every cycle (see CONTRACT.md).
TYPE ST_MagBotStatus :
STRUCT
    fTime       : LREAL;                                        // planned time of the last executed setpoint, s
    aAct        : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // actual mover poses now, mm, deg
    aSet        : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // last setpoint sent, mm, deg
    aWrench     : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // N, Nm
    nCycle      : UDINT;                                        // +1 every PLC cycle (Python's watchdog)
    nReadCount  : UDINT;                                        // setpoints consumed in total (PLC owns it)
    nLogCount   : UDINT;                                        // states logged in total
    nState      : UDINT;                                        // cState*
    nFault      : UDINT;                                        // cFault* bits, latched until cCmdReset
    nUnderruns  : UDINT;                                        // underruns since start
    nHeartbeatEcho : UDINT;                                     // last heartbeat seen
    nFeatures   : UDINT;                                        // cFeature* bits
END_STRUCT
END_TYPE
