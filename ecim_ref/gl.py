"""The one line that tells a user how to get offscreen rendering (`play`, `train --video-every`).

Kept apart from video.py because it must be printable when importing video.py
(MuJoCo's GL backend) is what failed.
"""

GL_HINT = ("offscreen rendering needs EGL or OSMesa; on Debian/Ubuntu: `apt-get install -y libegl1 libgl1-mesa-dri` "
           "(EGL, the default), or `apt-get install -y libosmesa6` and run with MUJOCO_GL=osmesa")
"""Printed when no GL backend loads."""
