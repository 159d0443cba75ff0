// PRG_MagBotXpu: initialises the XPlanar environment of TF5890 Tc3_XPlanarUtility once, outside the 1 ms motion
// task. Run it in a task of its own (e.g. 10 ms, lower priority than the motion task): Init walks the TcCOM
// objects of the XPlanar processing unit, which has no place in the motion task's 1 ms. MAIN reads the scope data
// through ipXpu only once bReady is TRUE (ipXpu is set before bReady and not changed afterwards).
PROGRAM PRG_MagBotXpu
VAR_OUTPUT
    bReady      : BOOL;                             // ipXpu may be used
    ipXpu       : I_TcIoXPlanarProcessingUnit;      // the processing unit of the tiles the movers fly on
END_VAR
VAR
    fbXPlanarEnvironment : FB_TcIoXPlanarEnvironment;
END_VAR

IF NOT bReady THEN
    IF fbXPlanarEnvironment.Init(TRUE) THEN
        fbXPlanarEnvironment.Init(FALSE);
        ipXpu := fbXPlanarEnvironment.XpuTcIo(1);
        bReady := ipXpu <> 0;
    END_IF
END_IF
END_PROGRAM
