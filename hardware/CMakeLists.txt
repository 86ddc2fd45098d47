# twinpick_hardware: serial ports, servo-bus protocols, ServoBusArm, real and replay cameras.
# It starts empty (the hardware issue fills it); the layering rules already hold:
# control, perception and POSIX only, never MuJoCo or sim.
add_library(twinpick_hardware INTERFACE)
target_link_libraries(twinpick_hardware INTERFACE twinpick_control twinpick_perception)
