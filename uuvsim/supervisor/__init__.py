"""The Supervisor module (paper §3.1): TASK's mission plan and V0's path, which COM sends."""
