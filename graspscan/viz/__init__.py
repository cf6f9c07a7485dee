"""Seeing grasps: glTF scenes and pictures (matplotlib, the ``viz`` extra)."""
