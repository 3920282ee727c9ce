// A deep copy of a YAML node whose scalars, sequences and maps carry no
// source position (yaml-cpp's Mark), for values that are not on any line
// of the file an error names: a `--set` override's value, or what a config
// merges in from its base file. Errors about such a node then give no line
// rather than a wrong one.
#pragma once

#include <yaml-cpp/yaml.h>

namespace toda::augment {

YAML::Node without_position(const YAML::Node& node);

}  // namespace toda::augment
