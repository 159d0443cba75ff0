// ST_MagBotImu (optional, [ads.symbols] imu): the platform tilt from an IMU wired to the PLC, for the gear-ratio
// calibration (experiment gear-calibration --backend ads). MAIN fills it when the IMU delivers a new sample.
TYPE ST_MagBotImu :
STRUCT
    fTime       : LREAL;                        // PLC time of the newest sample, s
    aTilt       : ARRAY [1..2] OF LREAL;        // platform alpha, beta as the IMU reads them, deg
    nSamples    : UDINT;                        // +1 per NEW sample only (Python refuses a count that did not move)
    nValid      : UDINT;                        // 1 while the IMU is healthy, else 0
END_STRUCT
END_TYPE
