# the twinpick CLI: thin wiring of the libraries
set(TWINPICK_APP_SOURCES main.cc sweep_cli.cc emulate_cli.cc deploy_cli.cc)
add_executable(twinpick ${TWINPICK_APP_SOURCES})
target_link_libraries(twinpick PRIVATE twinpick_sim twinpick_hardware twinpick_cell CLI11::CLI11 yaml-cpp
                      nlohmann_json::nlohmann_json
                      twinpick_warnings)
