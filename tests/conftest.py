import os

os.environ.setdefault("MUJOCO_GL", "egl")

# Import torch (and its triton backend) before any test creates an EGL context: loading
# triton's CUDA libraries after MuJoCo's EGL renderer segfaults in this process.
import torch  # noqa: E402,F401

try:
    import triton.runtime.autotuner  # noqa: E402,F401
except Exception:  # triton is optional (CPU-only torch wheels)
    pass
