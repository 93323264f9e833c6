#pragma once
// Cylinder tables (QSM) as CSV in TreeQSM's text-export column order, with a header row:
//   radius,length,start_x,start_y,start_z,axis_x,axis_y,axis_z,parent,extension,branch,
//   branch_order,position_in_branch,mad,SurfCov,added,UnmodRadius
// Metres; parent, extension, branch and position_in_branch are 1-based with 0 for none, as in
// TreeQSM; unknown mad/SurfCov/UnmodRadius are written as NaN. The tree summary is a
// two-column CSV (quantity,value) with units in the names.
#include <string>

#include "treerecon/core/cylinder_model.h"

namespace treerecon {

void write_qsm(const std::string& path, const CylinderModel& model);
// Throws InputError with the line at fault (wrong column count, a non-number, bad indices).
CylinderModel read_qsm(const std::string& path);

void write_tree_summary(const std::string& path, const TreeSummary& summary);
// The summary file beside a cylinder table: "trees/a.csv" -> "trees/a_tree.csv".
std::string tree_summary_path(const std::string& qsm_path);

}  // namespace treerecon
