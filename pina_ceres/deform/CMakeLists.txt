# Deformation between canonical and posed space: skinning fields (interface, voxel grid,
# body-derived, diffused and analytic fields, the skinning network's adapter), canonical bone
# transforms, forward skinning, correspondence search (Broyden) and implicit
# differentiation of its roots.
pina_add_module(deform DEPS pina_ceres_body pina_ceres_field pina_ceres_util)
