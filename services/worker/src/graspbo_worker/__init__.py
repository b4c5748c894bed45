"""graspbo's grasp worker: evaluates one grasp trial on a simulated (or real) hand."""
