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

# One executable per source folder (tests mirror the source tree). Catch tags pick the ctest
# label: [slow] -> slow, [scenario] -> scenario, everything else -> unit.
function(twinpick_test_folder folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cc)
  if(NOT sources)
    return()
  endif()
  set(exe twinpick_${folder}_tests)
  add_executable(${exe} ${sources})
  target_link_libraries(${exe} PRIVATE twinpick_test_support ${ARGN} twinpick_warnings)
  catch_discover_tests(${exe} TEST_SPEC "~[slow]~[scenario]" PROPERTIES LABELS unit)
  catch_discover_tests(${exe} TEST_SPEC "[slow]" PROPERTIES LABELS slow)
  catch_discover_tests(${exe} TEST_SPEC "[scenario]" PROPERTIES LABELS scenario)
endfunction()

twinpick_test_folder(perception twinpick_perception)
twinpick_test_folder(control twinpick_control)
twinpick_test_folder(sim twinpick_sim yaml-cpp nlohmann_json::nlohmann_json tinyxml2::tinyxml2)
twinpick_test_folder(apps twinpick_sim nlohmann_json::nlohmann_json)
# the CLI tests run the twinpick binary
add_dependencies(twinpick_apps_tests twinpick)
twinpick_test_folder(project)
