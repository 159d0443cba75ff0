// FB_MagBotIK: inverse kinematics of the 6D-Platform MagBot, for users who run the trajectory in the PLC.
// Mirrors src/magbot6d/kinematics.py (paper Eq. 1-7, gear ratios as fitted: platform deg per mover deg) in the
// XPlanar driver's units, mm and deg. tests/test_ads_plc_st.py parses the constants below and evaluates the
// assignments between "IK begin" and "IK end" against magbot6d.inverse_kinematics on random poses, so keep that
// block to plain assignments using + - * / ( ), SQRT, SIN, COS and the names declared here.
FUNCTION_BLOCK FB_MagBotIK
VAR_INPUT
    fX      : LREAL;        // platform x, mm
    fY      : LREAL;        // platform y, mm
    fZ      : LREAL;        // platform z (top surface of the platform centre above the tiles), mm
    fAlpha  : LREAL;        // platform tilt about x, deg
    fBeta   : LREAL;        // platform tilt about y, deg
    fGamma  : LREAL;        // platform yaw, deg
END_VAR
VAR_OUTPUT
    bValid          : BOOL;     // FALSE: the pose is outside the mechanism's limits; outputs keep their values
    fX1             : LREAL;    // mover 1 x, mm
    fY1             : LREAL;    // mover 1 y, mm
    fGamma1         : LREAL;    // mover 1 yaw, deg
    fX2             : LREAL;    // mover 2 x, mm
    fY2             : LREAL;    // mover 2 y, mm
    fGamma2         : LREAL;    // mover 2 yaw, deg
    fMoverDistance  : LREAL;    // d_m, mm
END_VAR
VAR CONSTANT
    cK          : LREAL := 156.0;       // link length k, mm (paper)
    cXb         : LREAL := 20.0;        // hinge offset x_b on the mover rail, mm (paper)
    cXt         : LREAL := 71.0;        // hinge offset x_t under the platform, mm (paper)
    cZb         : LREAL := 69.3;        // base hinge height z_b, mm (paper)
    cZt         : LREAL := 58.5;        // top hinge depth z_t, mm (paper)
    cZm         : LREAL := 1.0;         // mover flight height z_m, mm (paper's experiments)
    cSa         : LREAL := 0.119;       // gear ratio alpha, platform deg per mover deg (paper fit)
    cSb         : LREAL := 0.131;       // gear ratio beta (paper fit)
    cZMin       : LREAL := 205.0;       // platform z range, mm (paper)
    cZMax       : LREAL := 280.0;
    cAlphaMax   : LREAL := 14.0;        // platform tilt limits, deg (paper)
    cBetaMax    : LREAL := 14.0;
    cGammaMax   : LREAL := 360.0;       // platform yaw limit, deg
    cDegToRad   : LREAL := 0.017453292519943295;
END_VAR
VAR
    fRise       : LREAL;    // vertical rise of a link, mm
    fRunSq      : LREAL;    // squared horizontal run of a link, mm^2
    fHalf       : LREAL;    // d_m / 2, mm
    fGammaRad   : LREAL;
    fCos        : LREAL;
    fSin        : LREAL;
END_VAR

bValid := fZ >= cZMin AND fZ <= cZMax AND ABS(fAlpha) <= cAlphaMax AND ABS(fBeta) <= cBetaMax
          AND ABS(fGamma) <= cGammaMax;
IF NOT bValid THEN
    RETURN;
END_IF
// IK begin
fRise := fZ - cZm - cZb - cZt;
fRunSq := cK * cK - fRise * fRise;
fHalf := cXb + cXt + SQRT(fRunSq);
fMoverDistance := 2.0 * fHalf;
fGammaRad := fGamma * cDegToRad;
fCos := COS(fGammaRad);
fSin := SIN(fGammaRad);
fX1 := fX - fHalf * fCos;
fY1 := fY - fHalf * fSin;
fGamma1 := fGamma - fAlpha / cSa;
fX2 := fX + fHalf * fCos;
fY2 := fY + fHalf * fSin;
fGamma2 := fGamma - fBeta / cSb;
// IK end
END_FUNCTION_BLOCK
