# twinpick_perception: camera models, calibration, image pipelines (OpenCV + Eigen, no MuJoCo)
add_library(twinpick_perception
  camera.cc
)
target_include_directories(twinpick_perception PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(twinpick_perception
  PUBLIC Eigen3::Eigen ${OpenCV_LIBS}
  PRIVATE twinpick_warnings)
