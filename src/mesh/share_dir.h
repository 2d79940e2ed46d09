// Where an installed lcollision finds its data: `cmake --install` puts the programs in
// PREFIX/bin and their data (the MakeHuman assets, the report's three.js) in
// PREFIX/share/lcollision, so a program looks beside itself first, then falls back to the
// source and build trees it was built in (the compiled-in paths).
#pragma once
#include <string>

namespace lcol {

// DIR/../share/lcollision for the running executable's folder DIR (/proc/self/exe), when that
// folder exists; else "".
std::string installed_share_dir();

}  // namespace lcol
