"""The object's surface: meshes and point clouds loaded, contacts sampled on them.

``mesh`` loads and validates a mesh, ``bodies`` finds the outer surface of
overlapping bodies, ``sampling`` draws contacts on a mesh (the paper's §7.2
facet sampler, or by area), ``cloud`` reads point clouds and estimates their
normals, and ``objects`` tells a mesh from a cloud and dispatches.
"""
