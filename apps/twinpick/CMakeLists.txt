# the twinpick CLI: thin wiring of the libraries
file(GLOB TWINPICK_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(twinpick ${TWINPICK_APP_SOURCES})
target_link_libraries(twinpick PRIVATE twinpick_sim twinpick_hardware twinpick_cell CLI11::CLI11
                      twinpick_warnings)
