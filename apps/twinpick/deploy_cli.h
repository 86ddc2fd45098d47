// `twinpick deploy CONFIG`: the cell that `twinpick run` drives in simulation, on a servo bus
// (hardware::ServoBusArm) with real or streamed cameras (hardware::VideoCamera): the same
// perception pipeline, label reader, IK and cell state machine, with the installation (bins,
// table, base, tool, home) read from the same scenario. The CLI wiring, for main.cc; the config
// file is documented in docs/deploy.md.
#pragma once

#include <CLI/CLI.hpp>

namespace twinpick::apps {

// Adds the `deploy` subcommand. Exit codes: 0 the episode ended (table clear, nothing left that
// can be picked, a budget), 1 a run-time failure (a port, a servo or a camera that does not
// answer, a driver fault during the episode), 2 a wrong config, scenario or calibration file
// (nothing moved).
void add_deploy_command(CLI::App& app);

}  // namespace twinpick::apps
