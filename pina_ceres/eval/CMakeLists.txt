# Evaluation against ground truth: robust inside/outside (fast winding numbers), the
# paper's metrics (volumetric IoU, Chamfer-L2, normal consistency) and the scenario
# benchmark behind pina_bench (proxy-body baselines, mesh folders of any method), and
# colour images against ground truth (PSNR, SSIM).
pina_add_module(eval
  DEPS pina_ceres_geometry pina_ceres_body pina_ceres_io pina_ceres_util)
