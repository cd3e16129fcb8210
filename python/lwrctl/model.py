"""The LWR4 rigid-body model of model/ (docs/model.md, docs/python.md)."""
from ._lwrctl.model import *  # noqa: F401,F403
from ._lwrctl.model import FLANGE, NUM_FRAMES, NUM_JOINTS, WRIST, Frame, Model, default_params_path, read_params_file

__all__ = ["Frame", "Model", "FLANGE", "WRIST", "NUM_JOINTS", "NUM_FRAMES", "read_params_file", "default_params_path"]
