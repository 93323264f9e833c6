#pragma once
// Botanical parameters of the growth model (Stava et al. 2014, "Inverse procedural modelling
// of trees", Computer Graphics Forum 33(6), Table 1), plus a few of ours (cycles, pipe model,
// foliage). Every parameter has a documented range; loading rejects unknown names and values
// outside the range with an InputError naming the parameter and its range.
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace treerecon {

struct GrowthParameters {
  std::string name = "default";  // species name, informational

  // Geometry of buds and shoots (angles in degrees; "variance" is the standard deviation of a
  // normal draw, as in Stava et al.).
  int lateral_buds = 2;                    // lateral buds per node
  double branching_angle_mean = 45;        // lateral bud vs. parent axis
  double branching_angle_variance = 10;
  double roll_angle_mean = 137.5;          // phyllotaxis: roll between successive nodes
  double roll_angle_variance = 10;
  double apical_angle_variance = 10;       // random deviation of each new internode

  // Bud fate.
  double apical_bud_kill_probability = 0.02;   // per cycle: the shoot dies (inactive)
  double lateral_bud_kill_probability = 0.10;  // per cycle, per dormant lateral bud
  int max_bud_age = 8;                         // cycles a lateral bud stays dormant at most
  double apical_dominance_base = 1.0;          // inhibition of lateral buds by their apex
  double apical_dominance_distance_factor = 0.7;  // inhibition *= factor^(internodes to apex)
  double apical_dominance_age_factor = 0.9;       // inhibition *= factor^(bud age)

  // Growth.
  double growth_rate = 3.0;                // internodes per cycle of the main axis
  double internode_length = 0.3;           // metres for a 10 m tree (scaled by the volume height)
  double internode_length_age_factor = 0.98;  // length *= factor^(tree age)
  double apical_control_base = 1.0;        // >1 excurrent (leader dominates), <1 decurrent
  double apical_control_age_factor = 1.0;  // control *= factor^(tree age)
  double apical_control_level_factor = 1.0;   // control *= factor^(branch level)

  // Environment.
  double phototropism = 0.2;        // turn toward the light (up and out of the crown)
  double gravitropism = 0.05;       // > 0 turn up (against gravity), < 0 droop
  double low_branch_pruning = 0.2;  // lateral branches starting below this fraction of the height are removed
  double gravity_bending = 0.3;     // strength of bending of branches by their own weight
  int crowding = 6;                 // space competition: nodes per cell (two internodes wide) at most

  // Ours: simulation length, pipe model, foliage.
  int cycles = 20;                  // growth cycles (years); growth stops earlier when no bud can grow
  int max_internodes = 40000;       // safety cap on the size of the tree
  // Space colonization after the cycles (Runions et al. 2007): growth continues into the parts
  // of the volume the cycles left empty, so the crown fills the volume.
  int fill_cycles = 40;             // space-colonization steps at most (0 = off)
  double fill_kill_distance = 2.0;  // attraction-point spacing and kill distance, in internodes
  double pipe_exponent = 2.3;       // r^n = sum r_i^n at every junction (pipe model)
  double tip_radius = 0.004;        // metres; used only when the volume gives no trunk radius
  double leaf_size = 0.35;          // leaf card length, metres for a 10 m tree
  double leaf_aspect = 1.6;         // card length / width
  double leaves_per_internode = 2.0;   // mean cards per leaf-bearing internode (summer)
  int foliage_tip_count = 12;          // internodes carrying at most this many tips bear leaves
};

// One entry of the parameter table (docs/growth.md is written from the same values).
struct ParameterSpec {
  std::string_view name;
  bool integer;
  double min;
  double max;
  std::string_view unit;
  std::string_view meaning;
};

// All parameters in a fixed order.
const std::vector<ParameterSpec>& parameter_specs();

// Value of a parameter by name (as double); throws InternalError for an unknown name.
double parameter_value(const GrowthParameters& p, std::string_view name);
void set_parameter_value(GrowthParameters& p, std::string_view name, double value);

// Applies a JSON object of parameters on top of `base`. Keys: any parameter name, plus
// "name" (string), "description" (string, ignored) and "species" (a preset name to start from
// instead of `base`, applied first). Throws InputError(source, ...) for invalid JSON content,
// unknown names, wrong types and values outside their ranges.
GrowthParameters parameters_from_json(const nlohmann::json& j, const std::string& source,
                                      const GrowthParameters& base = {});
// Parses text then calls parameters_from_json.
GrowthParameters parameters_from_json_text(const std::string& text, const std::string& source,
                                           const GrowthParameters& base = {});

// Throws InputError(source, "<name> = <value> is outside [min, max]") for the first bad value.
void validate_parameters(const GrowthParameters& p, const std::string& source);

// Preset names shipped with the project (embedded in the binary), sorted.
std::vector<std::string> species_names();

// `name_or_path`: a preset name ("oak"), or a path to a JSON file (anything containing '/' or
// ending in ".json"). Presets are embedded in the binary; a name that is not embedded is looked
// up as <name>.json in the preset folder compiled in (data/species). Unknown names throw
// InputError listing the known presets.
GrowthParameters load_species(const std::string& name_or_path);

// The folder the presets were compiled from (data/species of the source tree).
std::string species_directory();

nlohmann::json parameters_to_json(const GrowthParameters& p);

}  // namespace treerecon
