// ST_MagBotSetpoint: one setpoint of the ring GVL_MagBot.aSetpoints, written by Python (see CONTRACT.md).
// Layout rule of every magbot6d struct: 8-byte fields first, then an even number of 4-byte fields, so no pack mode
// adds padding. ARRAY [1..cMovers, 1..6]: first index mover, second axis (x, y, z, a, b, c); the last index varies
// fastest. Units: positions mm and deg, velocities mm/s and deg/s, accelerations mm/s^2 and deg/s^2.
TYPE ST_MagBotSetpoint :
STRUCT
    fTime   : LREAL;                                        // planned time of this setpoint, s
    aPos    : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // mm, deg
    aVel    : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // mm/s, deg/s (feed-forward)
    aAcc    : ARRAY [1..GVL_MagBot.cMovers, 1..6] OF LREAL; // mm/s^2, deg/s^2 (feed-forward)
    nSeq    : UDINT;                                        // running number: the n-th setpoint carries n (mod 2^32)
    nFlags  : UDINT;                                        // cFlagRest, cFlagDetached
END_STRUCT
END_TYPE
