# twinpick_perception: camera models, calibration, image pipelines (OpenCV + Eigen, no MuJoCo)
file(GLOB TWINPICK_PERCEPTION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(twinpick_perception ${TWINPICK_PERCEPTION_SOURCES})
target_include_directories(twinpick_perception PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(twinpick_perception
  PUBLIC Eigen3::Eigen ${OpenCV_LIBS}
  PRIVATE twinpick_warnings)
