# twinpick_control: URDF descriptions, kinematics, trajectories, the ArmDriver seam
# (Eigen + urdfdom only, no MuJoCo)
add_library(twinpick_control
  robot_description.cc
  chain.cc
  ik.cc
  ur_ik.cc
  trajectory.cc
  cartesian_path.cc
  collision.cc
  arm_driver.cc
  control_loop.cc
  ideal_arm.cc
)
target_include_directories(twinpick_control PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(twinpick_control
  PUBLIC Eigen3::Eigen
  PRIVATE twinpick_urdfdom twinpick_warnings)

add_subdirectory(cell)
