#pragma once
// Duplicate keys of a YAML document. yaml-cpp keeps every pair of a map (node["k"] returns the
// first), so a key written twice is silently half-ignored; the loaders refuse it instead. Header
// only: for the libraries that already link yaml-cpp (fleet, mapping, the service).
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace fleetmpc {

/// Walks the node tree of `root`; returns "" when no map holds a key twice, else
/// "KEY: given twice (lines A and B)" with the key's full path (a.b[2].c). yaml-cpp resolves an
/// alias to its anchor's node: each list or map (known by where it starts in the text) is walked
/// once, so the walk is linear in the document's size however the aliases nest, and an alias
/// inside its own anchor (`a: &a [*a]`, a cycle that copying or printing the tree would follow
/// forever) is reported as "KEY: an alias refers to a node that contains it".
inline std::string findDuplicateKey(const YAML::Node& root) {
  struct Walker {
    std::string found;
    std::vector<int> open;  // start positions of the collections being walked
    std::set<int> done;     // and of those walked already
    void walk(const YAML::Node& n, const std::string& path) {
      if (!found.empty() || !n.IsDefined() || !(n.IsSequence() || n.IsMap())) return;
      const int at = n.Mark().pos;
      if (at >= 0) {
        if (std::find(open.begin(), open.end(), at) != open.end()) {
          found = (path.empty() ? "(top level)" : path) +
                  ": an alias refers to a node that contains it (a cycle)";
          return;
        }
        if (!done.insert(at).second) return;
      }
      if (open.size() >= 200) {
        found = path + ": nested deeper than 200 levels";
        return;
      }
      open.push_back(at);
      if (n.IsSequence()) {
        std::size_t i = 0;
        for (const YAML::Node& item : n) {
          walk(item, path + "[" + std::to_string(i++) + "]");
          if (!found.empty()) return;
        }
      } else {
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
          walk(kv.first, child);
          walk(kv.second, child);
          if (!found.empty()) return;
        }
      }
      open.pop_back();
    }
  };
  Walker w;
  w.walk(root, "");
  return w.found;
}

}  // namespace fleetmpc
