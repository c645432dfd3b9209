"""Figures of runs, below the command-line tools (no ROS import; matplotlib, headless).

:mod:`.common`: what every figure shares (``PlotError``, the largest values drawn, the
figure, legend and PNG writer); :mod:`.devices`: the device figures of a bag (gyro
against truth, star-tracker residuals, wheels, Allan deviation). ``tools/plot`` (the
command line) draws a run's own figures and calls these; the campaign figures are
:mod:`sdf_rotation_ros.montecarlo.figures`.
"""
