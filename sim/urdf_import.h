// Brings a robot URDF (models/*/*.urdf, the single source of truth for an arm) into MuJoCo as
// MJCF text that a scene can include.
//
// How MuJoCo 2.2.2 imports our URDFs (measured; tests/sim/urdf_import_test.cc checks each point):
// - Bodies: one body per <link>, named as the link, nested as the URDF tree. The root link is a
//   static child of <worldbody> (no free joint). A fixed joint adds no MuJoCo joint: its child is
//   a body welded at the joint origin (tool0 stays an empty, massless body: fusestatic="false").
//   Each body frame is the URDF child-link frame, so body xpos/xmat are the URDF link poses.
// - Joints: revolute -> hinge, prismatic -> slide, continuous -> unlimited hinge, named as in the
//   URDF, at the body origin, with the URDF axis. <limit lower upper> -> range with limited="true";
//   <dynamics damping friction> -> damping, frictionloss. Effort and velocity limits are dropped
//   (2.2.2 has no actuator force range on joints) and no actuators are made: take them from
//   control::RobotDescription. MuJoCo's joint order (qpos) is the body-tree order, which for our
//   serial arms is the URDF joint order (UrdfImport::joints lists it).
// - <inertial> -> the body's inertial (full inertia diagonalised); links without one are
//   massless (inertiafromgeom="false", so sim and control::RobotDescription agree on masses).
// - Geoms: every <visual> -> a geom with contype=0 conaffinity=0 group=1 density=0 (drawn, never
//   collides); every <collision> -> a geom with contype=1 conaffinity=1 group=0. Geom names are
//   not imported (2.2.2 ignores the URDF name attributes): find a link's geoms by body and group.
//   Box, cylinder and sphere map to MuJoCo's box, cylinder and sphere.
// - Colours: a visual's <material> colour (inline <color> or a top-level named material) becomes
//   that geom's rgba; no MuJoCo <material> assets are made. A <collision> geom takes the rgba of
//   the last <visual> before it in the same link (MuJoCo's default grey if there is none), so
//   our links, which give each collision right after its identical visual, draw in one colour
//   in both groups. Hide group 0 in renders if the doubled geoms matter.
// - MuJoCo's default collision filter excludes parent-child body pairs only; the arms' geometry
//   is authored so that no other pair touches at the reference poses (see models/README.md).
// - mj_saveLastXML writes numbers with 6 significant digits (%g): e.g. a 2*pi limit comes back
//   as 6.28319. Our URDFs use lengths with <= 6 digits and rotations that are multiples of pi/2,
//   which survive exactly, so FK of the saved MJCF matches the URDF to 1e-9.
#pragma once

#include <string>
#include <vector>

namespace twinpick::sim {

// The MJCF text MuJoCo 2.2.2 saves after loading the URDF at `urdf_path` with
// <mujoco><compiler discardvisual="false" fusestatic="false" inertiafromgeom="false"/></mujoco>
// added. A <mujoco> block the URDF has of its own is kept, with those three attributes set on
// its <compiler>; the block is rewritten in place on the lines it had, so the line numbers in
// MuJoCo's messages are the file's. balanceinertia and strippath keep MuJoCo's defaults: our
// inertias are physical (an invalid one is an error, not silently changed) and we use no meshes.
// The URDF is loaded from memory (mjVFS, under its absolute name, so the model directory is the
// URDF's); the saved text goes through a unique temporary file under
// std::filesystem::temp_directory_path(), removed after, and is reloaded once to check that it
// compiles. Throws std::runtime_error naming the URDF and the cause (missing file, not a
// <robot>, MuJoCo's parse, compile or save message). Thread-safe within twinpick (calls are
// serialised: mj_saveLastXML saves MuJoCo's process-wide last loaded model).
std::string urdf_to_mjcf(const std::string& urdf_path);

// What a scene builder needs besides the text: names, in MuJoCo's order.
struct UrdfImport {
  std::string mjcf;                 // as urdf_to_mjcf returns it: one <mujoco> document
  std::string model_name;           // the URDF robot name (<mujoco model=...>)
  std::string root_body;            // the root link's body, the one child of <worldbody>
  std::vector<std::string> bodies;  // every link body, depth first (MuJoCo body order)
  std::vector<std::string> joints;  // every hinge/slide joint in qpos order (one dof each)
};

// urdf_to_mjcf plus the names above, read from the compiled model. Throws as urdf_to_mjcf, and
// std::runtime_error if the URDF has a joint that is not one hinge or slide dof.
UrdfImport import_urdf(const std::string& urdf_path);

}  // namespace twinpick::sim
