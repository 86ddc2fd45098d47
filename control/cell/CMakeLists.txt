# twinpick_cell: the sorting cell, the one place where perception meets motion.
# It starts empty (the closed-loop issue fills it); the target exists so the layering rules
# already hold: it may link control and perception, never MuJoCo, sim or hardware.
add_library(twinpick_cell INTERFACE)
target_link_libraries(twinpick_cell INTERFACE twinpick_control twinpick_perception)
