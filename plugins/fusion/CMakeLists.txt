# rgbdflow_fusion_algo: covariance intersection with the weight rules of ALGORITHMS.md 6 and
# the baselines (paper sec. VI). Plain algorithm library, no framework types.
rgbdflow_add_library(rgbdflow_fusion_algo
  SOURCES src/covariance_intersection.cpp
  PUBLIC_LIBS Eigen3::Eigen)
target_include_directories(rgbdflow_fusion_algo PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

# Stage adapters (written later, in this folder): fusion.covariance_intersection wraps
# CovarianceIntersection (param "weights": one of the WeightRule names, which also covers the
# naive and nearest_camera baselines); the per-camera estimates are moved into the world frame
# with transform_to_world before fusion.
