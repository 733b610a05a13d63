"""Reference implementations: the readable per-equation Python code the kernels in src/ are checked against.

Never imported by src/.
"""
