// Keeps docs/reference.md complete: every key a configuration loader allows must be documented.
//
// The loaders name their allowed keys in string literals inside the braces of their key checks:
// `keys(node, path, {"a", "b"}, {...})` (fleet/src/scenario.cpp), `allowed(node, path, {...})`
// (src/service/service_config.cpp: the service: section and mission files) and
// `onlyKeys(node, key, {...})` (mapping/src/map_spec.cpp). src/map_scenario.cpp checks the map:
// section by comparisons and states its lists in its messages, "unknown key (allowed: a, b, d)".
// A key list is documented when docs/reference.md has, for one parent path P, every key k of the
// list as a backticked `P.k` (or `k` alone for the top level) in the first cell of a table row:
// `solver.kmax`, `drones[].bounds.umin`, `shapes[].radius`. The keys of one list must share the
// parent: a key documented elsewhere only does not count.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "fleetmpc/core/drone_model.hpp"

namespace {

std::string readText(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << "cannot open " << path;
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct KeyList {
  std::string where;  // file:line of the call
  std::vector<std::string> keys;
};

int lineOf(const std::string& text, std::size_t pos) {
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + pos, '\n'));
}

// The string literals inside the braces of every call `name(` in `text` (calls without braces,
// such as the function's own definition, give nothing).
std::vector<KeyList> callLists(const std::string& text, const std::string& file,
                               const std::string& name) {
  std::vector<KeyList> out;
  const std::regex call("(^|[^A-Za-z0-9_])" + name + "\\(");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), call); it != std::sregex_iterator();
       ++it) {
    const std::size_t open = static_cast<std::size_t>(it->position(0) + it->length(0)) - 1;
    int paren = 0, brace = 0;
    bool in_string = false;
    std::string literal;
    KeyList list{file + ":" + std::to_string(lineOf(text, open)), {}};
    for (std::size_t i = open; i < text.size(); ++i) {
      const char c = text[i];
      if (in_string) {
        if (c == '\\') {
          literal += text[++i];
        } else if (c == '"') {
          in_string = false;
          if (brace > 0) list.keys.push_back(literal);
        } else {
          literal += c;
        }
        continue;
      }
      if (c == '"') {
        in_string = true;
        literal.clear();
      } else if (c == '(') {
        ++paren;
      } else if (c == ')') {
        if (--paren == 0) break;
      } else if (c == '{') {
        ++brace;
      } else if (c == '}') {
        --brace;
      }
    }
    if (!list.keys.empty()) out.push_back(list);
  }
  return out;
}

// The lists stated in messages: "(allowed: a, b, c)".
std::vector<KeyList> messageLists(const std::string& text, const std::string& file) {
  std::vector<KeyList> out;
  const std::regex msg("\\(allowed: ([A-Za-z0-9_, ]+)\\)");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), msg); it != std::sregex_iterator();
       ++it) {
    KeyList list{file + ":" + std::to_string(lineOf(text, it->position(0))), {}};
    std::stringstream ss((*it)[1].str());
    std::string k;
    while (std::getline(ss, k, ',')) {
      k.erase(0, k.find_first_not_of(' '));
      k.erase(k.find_last_not_of(' ') + 1);
      if (!k.empty()) list.keys.push_back(k);
    }
    out.push_back(list);
  }
  return out;
}

// parent path -> the keys documented under it: every backticked `P.k` / `k` in the first cell of a
// table row ("| `solver.kmax` | integer | ..."); keys named in prose do not count.
std::map<std::string, std::set<std::string>> documented(const std::string& md) {
  std::map<std::string, std::set<std::string>> by_parent;
  const std::regex tick("`([^`]+)`");
  std::stringstream lines(md);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("|", 0) != 0) continue;
    const std::size_t end = line.find('|', 1);
    if (end == std::string::npos) continue;
    const std::string cell = line.substr(1, end - 1);
    for (auto it = std::sregex_iterator(cell.begin(), cell.end(), tick);
         it != std::sregex_iterator(); ++it) {
      const std::string token = (*it)[1].str();
      if (token.find(' ') != std::string::npos) continue;
      const std::size_t dot = token.rfind('.');
      if (dot == std::string::npos) {
        by_parent[""].insert(token);
      } else {
        by_parent[token.substr(0, dot)].insert(token.substr(dot + 1));
      }
    }
  }
  return by_parent;
}

const std::string kSource = FLEETMPC_SOURCE_DIR;

TEST(Reference, EveryLoaderKeyIsDocumented) {
  struct Loader {
    std::string file;
    std::vector<std::string> calls;  // key-check functions; empty: the messages' lists
  };
  const std::vector<Loader> loaders = {
      {"fleet/src/scenario.cpp", {"keys"}},
      {"src/service/service_config.cpp", {"allowed"}},
      {"mapping/src/map_spec.cpp", {"onlyKeys"}},
      {"src/map_scenario.cpp", {}},
  };
  std::vector<KeyList> lists;
  for (const Loader& l : loaders) {
    const std::string text = readText(kSource + "/" + l.file);
    std::vector<KeyList> found;
    for (const std::string& c : l.calls) {
      const auto more = callLists(text, l.file, c);
      found.insert(found.end(), more.begin(), more.end());
    }
    if (l.calls.empty()) found = messageLists(text, l.file);
    // A loader whose key checks this test no longer recognises must not pass silently.
    EXPECT_FALSE(found.empty()) << l.file << ": no key lists found; update test_reference.cpp";
    lists.insert(lists.end(), found.begin(), found.end());
  }
  std::size_t keys = 0;
  for (const KeyList& l : lists) keys += l.keys.size();
  EXPECT_GT(keys, 100u) << "fewer keys than the loaders had when this test was written";

  const auto docs = documented(readText(kSource + "/docs/reference.md"));
  for (const KeyList& l : lists) {
    // The parent that documents most of this list's keys.
    std::string best;
    std::size_t best_count = 0;
    for (const auto& [parent, ks] : docs) {
      std::size_t n = 0;
      for (const std::string& k : l.keys) n += ks.count(k);
      if (n > best_count || (n == best_count && n > 0 && parent.size() > best.size())) {
        best = parent;
        best_count = n;
      }
    }
    if (best_count == l.keys.size()) continue;
    std::string missing;
    for (const std::string& k : l.keys) {
      if (best_count == 0 || !docs.at(best).count(k)) {
        missing += " `" + (best.empty() ? k : best + "." + k) + "`";
      }
    }
    ADD_FAILURE() << "docs/reference.md does not document the keys allowed at " << l.where << ":"
                  << missing
                  << (best_count == 0 ? " (none of that list's keys is documented)"
                                      : " (the other keys of the list are under `" + best + "`)");
  }
}

// drones[].model's keys come from the drone model registry (fleet/src/scenario.cpp reads each
// type's parameters from it), not from a literal list: every registered type's parameters.
TEST(Reference, EveryRegisteredDroneModelParameterIsDocumented) {
  const auto docs = documented(readText(kSource + "/docs/reference.md"));
  const auto it = docs.find("drones[].model");
  ASSERT_NE(it, docs.end()) << "docs/reference.md documents no drones[].model key";
  EXPECT_TRUE(it->second.count("type")) << "`drones[].model.type` is not documented";
  const fleetmpc::DroneModelRegistry& r = fleetmpc::DroneModelRegistry::instance();
  EXPECT_GE(r.types().size(), 1u);
  for (const std::string& type : r.types()) {
    for (const fleetmpc::ModelParameter& p : r.find(type)->parameters) {
      EXPECT_TRUE(it->second.count(p.name))
          << "docs/reference.md does not document `drones[].model." << p.name
          << "`, a parameter of the drone model type '" << type << "'";
    }
  }
}

// The extraction itself, on a text with the loaders' shapes.
TEST(Reference, ExtractsTheAllowedKeyLists) {
  const std::string text =
      "void keys(const YAML::Node& n, const std::set<std::string>& allowed) const {}\n"
      "rd.keys(n, p + \".weights\", {\"q\", \"r\"}, {\"q\"});\n"
      "rd.keys(root, \"\",\n  {\"name\", \"duration\"},\n  {});\n";
  const auto lists = callLists(text, "f.cpp", "keys");
  ASSERT_EQ(lists.size(), 2u);
  EXPECT_EQ(lists[0].keys, (std::vector<std::string>{"q", "r", "q"}));
  EXPECT_EQ(lists[1].keys, (std::vector<std::string>{"name", "duration"}));
  EXPECT_EQ(lists[1].where, "f.cpp:3");
  const auto msgs = messageLists("fail(f, k, \"unknown key (allowed: a, b, d)\");", "m.cpp");
  ASSERT_EQ(msgs.size(), 1u);
  EXPECT_EQ(msgs[0].keys, (std::vector<std::string>{"a", "b", "d"}));
  const auto docs = documented(
      "| `solver.kmax` | integer |\n| `drones[].bounds.umin` | x |\n| `name` | `prose` |\n"
      "`solver.zeta` in prose, `not a key`\n");
  EXPECT_EQ(docs.at("solver").count("kmax"), 1u);
  EXPECT_EQ(docs.at("solver").count("zeta"), 0u);
  EXPECT_EQ(docs.at("").count("prose"), 0u);
  EXPECT_EQ(docs.at("drones[].bounds").count("umin"), 1u);
  EXPECT_EQ(docs.at("").count("name"), 1u);
}

}  // namespace
