"""Our own robot and scene models (URDF/SDF), installed as the ``tbz_drake_models`` package.

Drake's ``package://tbz_drake_models/...`` URLs resolve here through ``package.xml``.
"""
