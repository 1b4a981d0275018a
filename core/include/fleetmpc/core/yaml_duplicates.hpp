#pragma once
// Duplicate keys of a YAML document. yaml-cpp keeps every pair of a map (node["k"] returns the
// first), so a key written twice is silently half-ignored; the loaders refuse it instead. Header
// only: for the libraries that already link yaml-cpp (fleet, mapping, the service).
#include <yaml-cpp/yaml.h>

#include <map>
#include <string>

namespace fleetmpc {

/// Walks the node tree of `root`; returns "" when no map holds a key twice, else
/// "KEY: given twice (lines A and B)" with the key's full path (a.b[2].c). yaml-cpp resolves an
/// alias to its anchor's node, so a document of nested aliases expands exponentially: the walk
/// stops after kMaxNodes nodes and 200 levels (the loaders read only the keys they know).
inline std::string findDuplicateKey(const YAML::Node& root) {
  constexpr long kMaxNodes = 1000000;
  struct Walker {
    std::string found;
    long budget = kMaxNodes;
    void walk(const YAML::Node& n, const std::string& path, int depth) {
      if (!found.empty() || depth > 200 || --budget < 0 || !n.IsDefined()) return;
      if (n.IsSequence()) {
        std::size_t i = 0;
        for (const YAML::Node& item : n) {
          walk(item, path + "[" + std::to_string(i++) + "]", depth + 1);
          if (!found.empty()) return;
        }
      } else if (n.IsMap()) {
        std::map<std::string, int> lines;  // key -> first line (1-based)
        for (const auto& kv : n) {
          const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : "<complex key>";
          const std::string child = path.empty() ? key : path + "." + key;
          const int line = kv.first.Mark().line + 1;
          const auto [it, fresh] = lines.emplace(key, line);
          if (!fresh && kv.first.IsScalar()) {
            found = child + ": given twice (lines " + std::to_string(it->second) + " and " +
                    std::to_string(line) + "); yaml-cpp would keep only the first";
            return;
          }
          walk(kv.second, child, depth + 1);
          if (!found.empty()) return;
        }
      }
    }
  };
  Walker w;
  w.walk(root, "", 0);
  return w.found;
}

}  // namespace fleetmpc
