#include "treerecon/growth/parameters.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <variant>

#include <nlohmann/json.hpp>

#include "growth/embedded_presets.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

#ifndef TREERECON_SPECIES_DIR
#define TREERECON_SPECIES_DIR "data/species"
#endif

namespace treerecon {

namespace {

using Member = std::variant<int GrowthParameters::*, double GrowthParameters::*>;

struct Entry {
  ParameterSpec spec;
  Member member;
};

// Ranges: Stava et al. 2014 list these parameters (their Table 1) with the ranges they searched;
// where we could not recall their exact bounds we use botanically sensible ones (docs/growth.md).
const std::vector<Entry>& entries() {
  using P = GrowthParameters;
  static const std::vector<Entry> table{
      {{"lateral_buds", true, 1, 4, "buds", "lateral buds per node"}, &P::lateral_buds},
      {{"branching_angle_mean", false, 0, 180, "deg", "angle between a lateral bud and its parent axis"},
       &P::branching_angle_mean},
      {{"branching_angle_variance", false, 0, 90, "deg", "standard deviation of the branching angle"},
       &P::branching_angle_variance},
      {{"roll_angle_mean", false, 0, 180, "deg", "roll of the bud ring between successive nodes (phyllotaxis)"},
       &P::roll_angle_mean},
      {{"roll_angle_variance", false, 0, 90, "deg", "standard deviation of the roll angle"},
       &P::roll_angle_variance},
      {{"apical_angle_variance", false, 0, 90, "deg", "random deviation of each new internode from its shoot's heading"},
       &P::apical_angle_variance},
      {{"apical_bud_kill_probability", false, 0, 1, "", "chance per cycle that a shoot's apical bud dies (the shoot stops)"},
       &P::apical_bud_kill_probability},
      {{"lateral_bud_kill_probability", false, 0, 1, "", "chance per cycle that a dormant lateral bud dies"},
       &P::lateral_bud_kill_probability},
      {{"max_bud_age", true, 1, 50, "cycles", "dormant lateral buds older than this die"}, &P::max_bud_age},
      {{"apical_dominance_base", false, 0, 5, "", "inhibition of lateral buds by the apex of their shoot"},
       &P::apical_dominance_base},
      {{"apical_dominance_distance_factor", false, 0, 1, "", "inhibition is multiplied by this per internode between bud and apex"},
       &P::apical_dominance_distance_factor},
      {{"apical_dominance_age_factor", false, 0, 2, "", "inhibition is multiplied by this per cycle of bud age"},
       &P::apical_dominance_age_factor},
      {{"growth_rate", false, 0.1, 10, "internodes/cycle", "internodes added per cycle by a shoot of full vigour"},
       &P::growth_rate},
      {{"internode_length", false, 0.02, 1.5, "m", "internode length for a 10 m tree (scaled by the volume's height)"},
       &P::internode_length},
      {{"internode_length_age_factor", false, 0.5, 1.2, "", "internode length is multiplied by this per cycle of tree age"},
       &P::internode_length_age_factor},
      {{"apical_control_base", false, 0.1, 5, "", "vigour ratio of an axis to its laterals: >1 excurrent, <1 decurrent"},
       &P::apical_control_base},
      {{"apical_control_age_factor", false, 0.5, 1.5, "", "apical control is multiplied by this per cycle of tree age"},
       &P::apical_control_age_factor},
      {{"apical_control_level_factor", false, 0.5, 1.5, "", "apical control is multiplied by this per branch level"},
       &P::apical_control_level_factor},
      {{"phototropism", false, 0, 1, "", "turning of new growth toward the light (up and out of the crown)"},
       &P::phototropism},
      {{"gravitropism", false, -1, 1, "", "turning of new growth against gravity (> 0 up, < 0 down)"},
       &P::gravitropism},
      {{"low_branch_pruning", false, 0, 0.9, "", "lateral branches starting below this fraction of the tree height are removed"},
       &P::low_branch_pruning},
      {{"gravity_bending", false, 0, 1, "", "bending of branches by their own weight (0 = rigid)"},
       &P::gravity_bending},
      {{"crowding", true, 1, 64, "nodes/cell", "space competition: a cell two internodes wide holds at most this many nodes"},
       &P::crowding},
      {{"cycles", true, 1, 60, "cycles", "growth cycles (years) simulated at most"}, &P::cycles},
      {{"max_internodes", true, 10, 1000000, "internodes", "growth stops at this many internodes"},
       &P::max_internodes},
      {{"fill_cycles", true, 0, 200, "steps", "space-colonization steps into the unfilled volume after the cycles (0 = off)"},
       &P::fill_cycles},
      {{"fill_kill_distance", false, 1, 6, "internodes", "attraction-point spacing and kill distance of the fill"},
       &P::fill_kill_distance},
      {{"pipe_exponent", false, 1.5, 3, "", "pipe model exponent n in r^n = sum of the children's r^n"},
       &P::pipe_exponent},
      {{"tip_radius", false, 0.0005, 0.05, "m", "radius of branch tips when the volume gives no trunk radius"},
       &P::tip_radius},
      {{"leaf_size", false, 0.02, 2, "m", "leaf card length for a 10 m tree (summer; scaled by the height)"},
       &P::leaf_size},
      {{"leaf_aspect", false, 0.2, 8, "", "leaf card length / width"}, &P::leaf_aspect},
      {{"leaves_per_internode", false, 0, 20, "cards", "mean leaf cards per leaf-bearing internode (summer)"},
       &P::leaves_per_internode},
      {{"foliage_tip_count", true, 1, 100000, "tips", "internodes that carry at most this many branch tips bear leaves"},
       &P::foliage_tip_count},
  };
  return table;
}

const Entry* find_entry(std::string_view name) {
  for (const auto& e : entries()) {
    if (e.spec.name == name) return &e;
  }
  return nullptr;
}

std::string format_number(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

std::string json_type_name(const nlohmann::json& v) {
  if (v.is_number()) return "number";
  return v.type_name();
}

// Line and column (1-based) of a byte offset, for parse errors.
std::pair<std::size_t, std::size_t> line_column(const std::string& text, std::size_t byte) {
  std::size_t line = 1, col = 1;
  for (std::size_t i = 0; i < std::min(byte, text.size()); ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return {line, col};
}

const detail::EmbeddedPreset* find_embedded(const std::string& name) {
  for (const auto& p : detail::embedded_presets()) {
    if (name == p.name) return &p;
  }
  return nullptr;
}

bool looks_like_path(const std::string& s) {
  return s.find('/') != std::string::npos || s.find('\\') != std::string::npos ||
         (s.size() > 5 && s.compare(s.size() - 5, 5, ".json") == 0);
}

GrowthParameters load_species_depth(const std::string& name_or_path, int depth);

}  // namespace

const std::vector<ParameterSpec>& parameter_specs() {
  static const std::vector<ParameterSpec> specs = [] {
    std::vector<ParameterSpec> s;
    for (const auto& e : entries()) s.push_back(e.spec);
    return s;
  }();
  return specs;
}

double parameter_value(const GrowthParameters& p, std::string_view name) {
  const Entry* e = find_entry(name);
  if (!e) throw InternalError("parameter_value", "unknown parameter " + std::string(name));
  return std::visit([&](auto m) { return static_cast<double>(p.*m); }, e->member);
}

void set_parameter_value(GrowthParameters& p, std::string_view name, double value) {
  const Entry* e = find_entry(name);
  if (!e) throw InternalError("set_parameter_value", "unknown parameter " + std::string(name));
  std::visit(
      [&](auto m) {
        using T = std::remove_reference_t<decltype(p.*m)>;
        p.*m = static_cast<T>(value);
      },
      e->member);
}

void validate_parameters(const GrowthParameters& p, const std::string& source) {
  for (const auto& e : entries()) {
    const double v = parameter_value(p, e.spec.name);
    if (!std::isfinite(v) || v < e.spec.min || v > e.spec.max) {
      throw InputError(source, std::string(e.spec.name) + " = " + format_number(v) + " is outside [" +
                                   format_number(e.spec.min) + ", " + format_number(e.spec.max) + "]");
    }
  }
}

namespace {

GrowthParameters from_json_depth(const nlohmann::json& j, const std::string& source,
                                 const GrowthParameters& base, int depth) {
  if (!j.is_object()) {
    throw InputError(source, "expected a JSON object of growth parameters, got " + json_type_name(j));
  }
  GrowthParameters p = base;
  if (j.contains("species")) {
    const auto& s = j.at("species");
    if (!s.is_string()) throw InputError(source, "species must be a string, got " + json_type_name(s));
    if (depth > 4) throw InputError(source, "species presets refer to each other too deeply");
    p = load_species_depth(s.get<std::string>(), depth + 1);
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& key = it.key();
    const auto& v = it.value();
    if (key == "species") continue;
    if (key == "name" || key == "description") {
      if (!v.is_string()) throw InputError(source, key + " must be a string, got " + json_type_name(v));
      if (key == "name") p.name = v.get<std::string>();
      continue;
    }
    const Entry* e = find_entry(key);
    if (!e) {
      throw InputError(source, "unknown parameter '" + key + "' (see docs/growth.md for the list)");
    }
    if (!v.is_number()) {
      throw InputError(source, key + " must be a number, got " + json_type_name(v));
    }
    const double x = v.get<double>();
    if (e->spec.integer && (v.is_number_float() && x != std::floor(x))) {
      throw InputError(source, key + " must be an integer, got " + format_number(x));
    }
    if (!std::isfinite(x) || x < e->spec.min || x > e->spec.max) {
      throw InputError(source, key + " = " + format_number(x) + " is outside [" + format_number(e->spec.min) +
                                   ", " + format_number(e->spec.max) + "]");
    }
    set_parameter_value(p, key, x);
  }
  validate_parameters(p, source);
  return p;
}

GrowthParameters from_text_depth(const std::string& text, const std::string& source,
                                 const GrowthParameters& base, int depth) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    const auto [line, col] = line_column(text, e.byte > 0 ? e.byte - 1 : 0);
    throw InputError(source, "not valid JSON (line " + std::to_string(line) + ", column " +
                                 std::to_string(col) + ")");
  }
  return from_json_depth(j, source, base, depth);
}

GrowthParameters load_species_depth(const std::string& name_or_path, int depth) {
  if (looks_like_path(name_or_path)) {
    require_readable_file(name_or_path);
    const auto bytes = read_file_bytes(name_or_path);
    return from_text_depth(std::string(bytes.begin(), bytes.end()), name_or_path, GrowthParameters{}, depth);
  }
  if (const auto* e = find_embedded(name_or_path)) {
    GrowthParameters p = from_text_depth(e->json, "species preset " + name_or_path, GrowthParameters{}, depth);
    if (p.name == "default") p.name = name_or_path;
    return p;
  }
  const std::filesystem::path file = std::filesystem::path(species_directory()) / (name_or_path + ".json");
  bool plain_name = !name_or_path.empty() &&
                    std::all_of(name_or_path.begin(), name_or_path.end(), [](char c) {
                      return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
                    });
  if (plain_name && std::filesystem::is_regular_file(file)) {
    const auto bytes = read_file_bytes(file.string());
    GrowthParameters p = from_text_depth(std::string(bytes.begin(), bytes.end()), file.string(), GrowthParameters{}, depth);
    if (p.name == "default") p.name = name_or_path;
    return p;
  }
  std::string known;
  for (const auto& n : species_names()) known += (known.empty() ? "" : ", ") + n;
  throw InputError(name_or_path, "unknown species (known: " + known + "; or give a PARAMS.json file)");
}

}  // namespace

GrowthParameters parameters_from_json(const nlohmann::json& j, const std::string& source,
                                      const GrowthParameters& base) {
  return from_json_depth(j, source, base, 0);
}

GrowthParameters parameters_from_json_text(const std::string& text, const std::string& source,
                                           const GrowthParameters& base) {
  return from_text_depth(text, source, base, 0);
}

std::vector<std::string> species_names() {
  std::vector<std::string> names;
  for (const auto& p : detail::embedded_presets()) names.emplace_back(p.name);
  std::sort(names.begin(), names.end());
  return names;
}

GrowthParameters load_species(const std::string& name_or_path) { return load_species_depth(name_or_path, 0); }

std::string species_directory() { return TREERECON_SPECIES_DIR; }

nlohmann::json parameters_to_json(const GrowthParameters& p) {
  nlohmann::json j = nlohmann::json::object();
  j["name"] = p.name;
  for (const auto& e : entries()) {
    const double v = parameter_value(p, e.spec.name);
    if (e.spec.integer) {
      j[std::string(e.spec.name)] = static_cast<long long>(v);
    } else {
      j[std::string(e.spec.name)] = v;
    }
  }
  return j;
}

}  // namespace treerecon
