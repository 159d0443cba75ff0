// ST_MagBotState: one executed cycle in the state log GVL_MagBot.aStateLog, written by the PLC (see CONTRACT.md).
TYPE ST_MagBotState :
STRUCT
    fTime   : LREAL;                                        // planned time of the executed setpoint, s
    aAct    : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // actual mover poses, mm, deg
    aSet    : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // executed setpoint, mm, deg
    aWrench : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // controller forces and torques, N, Nm (cFeatureWrench)
    nCycle  : UDINT;                                        // PLC cycle counter
    nSeq    : UDINT;                                        // nSeq of the executed setpoint
END_STRUCT
END_TYPE
