find_package(Catch2 2 REQUIRED)
include(Catch)

# shared fixtures (a rendered test scene, temp dirs, ...) and the Catch2 main
file(GLOB TWINPICK_TEST_SUPPORT CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cc)
add_library(twinpick_test_support STATIC ${TWINPICK_TEST_SUPPORT})
target_include_directories(twinpick_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(twinpick_test_support PUBLIC Catch2::Catch2 twinpick_perception twinpick_control
                      PRIVATE twinpick_warnings)
target_compile_definitions(twinpick_test_support PUBLIC
  TWINPICK_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TWINPICK_BINARY_DIR="${PROJECT_BINARY_DIR}")

# sanitizer build: Mesa's own leaks are suppressed (see sanitizers/lsan.supp) in every test and in
# the processes it starts; ours still fail the test. UBSan needs no suppressions: it only checks
# code compiled with -fsanitize, i.e. ours, and stops at the first error.
set(twinpick_test_properties "")
if(TWINPICK_SANITIZE)
  set(twinpick_test_properties ENVIRONMENT
      "LSAN_OPTIONS=suppressions='${CMAKE_CURRENT_SOURCE_DIR}/sanitizers/lsan.supp'")
endif()

# One executable per source folder (tests mirror the source tree). Catch tags pick the ctest
# label: [slow] -> slow, [scenario] -> scenario, [hil] -> hil (hardware-in-the-loop: the servo
# emulator on a pseudo-terminal), everything else -> unit.
function(twinpick_test_folder folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cc)
  if(NOT sources)
    return()
  endif()
  set(exe twinpick_${folder}_tests)
  add_executable(${exe} ${sources})
  target_link_libraries(${exe} PRIVATE twinpick_test_support ${ARGN} twinpick_warnings)
  if(TWINPICK_SANITIZE)
    # keeps Mesa's DRI drivers loaded so that LeakSanitizer can see their state (see the file)
    target_sources(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/sanitizers/keep_dri_drivers.cc)
    target_link_libraries(${exe} PRIVATE ${CMAKE_DL_LIBS})
    target_link_options(${exe} PRIVATE -Wl,--export-dynamic-symbol=dlopen)
  endif()
  # (--warn NoTests: a ctest test whose name matches no test case fails instead of passing
  # with nothing run)
  catch_discover_tests(${exe} TEST_SPEC "~[slow]~[scenario]~[hil]" EXTRA_ARGS --warn NoTests
                       PROPERTIES LABELS unit ${twinpick_test_properties})
  catch_discover_tests(${exe} TEST_SPEC "[slow]" EXTRA_ARGS --warn NoTests
                       PROPERTIES LABELS slow ${twinpick_test_properties})
  catch_discover_tests(${exe} TEST_SPEC "[scenario]" EXTRA_ARGS --warn NoTests
                       PROPERTIES LABELS scenario ${twinpick_test_properties})
  # (alone: the twin's physics follows wall time, and a starved emulator lags its servos'
  # goals until the driver's following-error check faults)
  catch_discover_tests(${exe} TEST_SPEC "[hil]" EXTRA_ARGS --warn NoTests
                       PROPERTIES LABELS hil RUN_SERIAL TRUE ${twinpick_test_properties})
endfunction()

twinpick_test_folder(perception twinpick_perception)
twinpick_test_folder(control twinpick_control)
twinpick_test_folder(cell twinpick_cell)
twinpick_test_folder(hardware twinpick_hardware)
twinpick_test_folder(sim twinpick_sim yaml-cpp nlohmann_json::nlohmann_json tinyxml2::tinyxml2)
twinpick_test_folder(apps twinpick_sim nlohmann_json::nlohmann_json)
# the CLI tests run the twinpick binary
add_dependencies(twinpick_apps_tests twinpick)
twinpick_test_folder(project)

# The scenario regression suite (ctest label `scenario`): every scenarios/regression/*.yaml is
# one `twinpick run`; its expect: block decides the exit code, so a scenario is a test. The
# episode's outputs (report.json, junit.xml, report.html, keyframes) stay in scenario_out/.
file(GLOB TWINPICK_REGRESSION_SCENARIOS CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/scenarios/regression/*.yaml)
# the second paper's cell (the SO-101 with a jaw, the top camera, four areas) is also the
# hardware path's twin (twinpick emulate / deploy), so it stays at scenarios/so101_jaw.yaml
list(APPEND TWINPICK_REGRESSION_SCENARIOS ${PROJECT_SOURCE_DIR}/scenarios/so101_jaw.yaml)
foreach(file ${TWINPICK_REGRESSION_SCENARIOS})
  get_filename_component(name ${file} NAME_WE)
  add_test(NAME "scenario: ${name}"
           COMMAND twinpick run ${file} --out ${PROJECT_BINARY_DIR}/scenario_out/${name} --quiet)
  set_tests_properties("scenario: ${name}" PROPERTIES LABELS scenario TIMEOUT 900
                       ${twinpick_test_properties})
endforeach()
