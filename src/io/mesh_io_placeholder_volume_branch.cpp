// TEMPORARY (volume branch only): a minimal OBJ-only write_mesh/write_meshes/read_meshes so this
// branch links before the io module lands. DELETE THIS FILE AT MERGE; the real mesh_io.cpp
// replaces it.
#include <fstream>
#include <sstream>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/mesh_io.h"

namespace treerecon {

void write_meshes(const std::string& path, const std::vector<Mesh>& meshes) {
  if (file_extension(path) != "obj") throw InputError(path, "this build writes meshes as .obj only");
  write_file_atomically(path, [&](std::ostream& out) {
    std::size_t base = 1;
    for (const auto& m : meshes) {
      out << "o " << (m.name.empty() ? "mesh" : m.name) << "\n";
      for (const auto& p : m.positions)
        out << "v " << p.x() + m.origin.x() << " " << p.y() + m.origin.y() << " " << p.z() + m.origin.z() << "\n";
      for (const auto& n : m.normals) out << "vn " << n.x() << " " << n.y() << " " << n.z() << "\n";
      const bool nn = m.normals.size() == m.positions.size();
      for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
        out << "f";
        for (int k = 0; k < 3; ++k) {
          const std::size_t i = m.indices[t + static_cast<std::size_t>(k)] + base;
          out << " " << i;
          if (nn) out << "//" << i;
        }
        out << "\n";
      }
      base += m.positions.size();
    }
  });
}

void write_mesh(const std::string& path, const Mesh& mesh) { write_meshes(path, {mesh}); }

std::vector<Mesh> read_meshes(const std::string& path) {
  if (file_extension(path) != "obj") throw InputError(path, "this build reads meshes as .obj only");
  std::ifstream in(path);
  if (!in) throw IoError(path, "cannot open");
  Mesh m;
  m.up = UpAxis::Y;
  std::string line;
  std::size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ss(line);
    std::string tag;
    ss >> tag;
    if (tag == "v") {
      float x, y, z;
      if (!(ss >> x >> y >> z)) throw InputError(path, "line " + std::to_string(lineno) + ": bad vertex");
      m.positions.emplace_back(x, y, z);
    } else if (tag == "f") {
      std::string tok;
      std::vector<std::uint32_t> f;
      while (ss >> tok) f.push_back(static_cast<std::uint32_t>(std::stoul(tok.substr(0, tok.find('/')))) - 1);
      for (std::size_t k = 1; k + 1 < f.size(); ++k) m.indices.insert(m.indices.end(), {f[0], f[k], f[k + 1]});
    }
  }
  m.validate(path);
  return {m};
}

}  // namespace treerecon
