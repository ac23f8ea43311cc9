#include "core/io/output_h5.hpp"

#include <algorithm>
#include <array>
#include <cstdio>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "core/io/h5_util.hpp"
#include "core/io/input_error.hpp"
#include "core/io/run_folder.hpp"
#include "core/measure/measure_fracture.hpp"
#include "core/step/yield_flag.hpp"

namespace fracdem::io {

namespace {

constexpr const char* k_h5_name = "result.h5";
constexpr const char* k_xmf_name = "result.xmf";
// Rows are appended one at a time, so a chunk of one value would cost a chunk (and its
// index entry) per row; 256 doubles (2 KiB) keep short runs small and long ones cheap.
constexpr hsize_t k_series_chunk = 256;

std::filesystem::path tmp_of(const std::filesystem::path& p) {
  return std::filesystem::path(p.string() + ".tmp");
}

std::string frame_group(std::size_t index) {
  char buf[24];  // room for any size_t
  std::snprintf(buf, sizeof buf, "%06zu", index);
  return buf;
}

// Shortest decimal that reads back to the same double.
std::string exact(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string wall_label(const core::Wall& w, std::size_t k) {
  return w.name.empty() ? std::to_string(k) : w.name;
}

}  // namespace

struct ResultWriter::Impl {
  h5::Handle file, series, frames, topology, fracture;
  std::vector<h5::Handle> series_sets;
  std::vector<std::size_t> vertex_counts;  // sizes of the /topology/vertices_N written so far
};

SeriesRow standard_series(const core::System& s) {
  const core::Energy& e = s.energy;
  SeriesRow row = {{"time", s.time},
                   {"step", static_cast<double>(s.step)},
                   {"energy_kinetic", e.kinetic},
                   {"energy_elastic_contact", e.elastic_contact},
                   {"energy_elastic_bond", e.elastic_bond},
                   {"energy_elastic_wall", e.elastic_wall},
                   {"energy_work_gravity", e.work_gravity},
                   {"energy_work_walls", e.work_walls},
                   {"energy_work_boundary", e.work_boundary},
                   {"energy_damping", e.damping},
                   {"energy_friction", e.friction},
                   {"energy_plastic", e.plastic},
                   {"energy_bond_break", e.bond_break}};
  for (std::size_t k = 0; k < s.walls.size(); ++k) {
    const core::Wall& w = s.walls[k];
    const std::string p = "wall_" + wall_label(w, k) + "_";
    row.insert(row.end(), {{p + "force_x", w.force[0]},
                           {p + "force_y", w.force[1]},
                           {p + "force_z", w.force[2]},
                           {p + "stress", w.stress},
                           {p + "disp_x", w.displacement[0]},
                           {p + "disp_y", w.displacement[1]},
                           {p + "disp_z", w.displacement[2]}});
  }
  row.insert(row.end(), {{"bonds", static_cast<double>(s.bonds.size())},
                         {"bonds_broken", static_cast<double>(s.bonds_broken)},
                         {"contacts", static_cast<double>(s.counters.contacts)},
                         {"sliding", static_cast<double>(s.counters.sliding)}});
  return row;
}

std::vector<std::uint8_t> plastic_flags(const core::System& s) {
  std::vector<std::uint8_t> flag(s.particles.size(), 0);
  for (std::size_t k = 0; k < flag.size(); ++k)
    flag[k] = (s.particles.flags[k] & core::k_yielded) != 0 ? 1 : 0;
  return flag;
}

std::vector<std::uint32_t> broken_bond_counts(const core::System& s) {
  const core::ParticleStore& p = s.particles;
  // Ids are dense (assigned in creation order), so a flat table maps id to index.
  std::vector<std::uint32_t> index_of(p.next_id(), UINT32_MAX);
  for (std::size_t k = 0; k < p.size(); ++k) index_of[p.id[k]] = static_cast<std::uint32_t>(k);
  std::vector<std::uint32_t> count(p.size(), 0);
  for (const core::Crack& c : s.cracks)
    for (core::ParticleId id : {c.id_i, c.id_j})
      if (id < index_of.size() && index_of[id] != UINT32_MAX) ++count[index_of[id]];
  return count;
}

ResultWriter::ResultWriter(const std::filesystem::path& dir, std::string_view case_text,
                           const RunMeta& meta)
    : dir_(dir), impl_(std::make_unique<Impl>()) {
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec)
    throw core::EnvironmentError("cannot create output directory '" + dir_.string() +
                                 "': " + ec.message());
  for (const char* name : {k_h5_name, k_xmf_name}) core::remove_entry(dir_ / name);
  Impl& m = *impl_;
  try {
    // Set first: a create that fails half-way (a full disk) may leave the file behind.
    created_ = true;
    m.file = h5::create_file(tmp_of(dir_ / k_h5_name));
    h5::write_string_dataset(m.file, "case", case_text);
    h5::Handle g = h5::create_group(m.file, "meta", true);
    h5::write_attr(g, "version", meta.version);
    h5::write_attr(g, "git_revision", meta.git_revision);
    h5::write_attr(g, "kernel", meta.kernel);
    h5::write_attr(g, "threads", meta.threads);
    h5::write_attr(g, "dt", meta.dt);
    h5::write_attr(g, "precision", meta.precision);
    h5::write_attr(g, "overrides", meta.overrides);
    m.series = h5::create_group(m.file, "series");
    m.frames = h5::create_group(m.file, "frames");
  } catch (...) {
    // No destructor runs for a half-built writer; its temporary must still go.
    discard();
    throw;
  }
}

ResultWriter::~ResultWriter() {
  if (!finished_) discard();
}

void ResultWriter::discard() noexcept {
  impl_.reset();
  // Only what this writer made: a name it never created may be another writer's.
  if (!created_) return;
  std::error_code ec;
  std::filesystem::remove(tmp_of(dir_ / k_h5_name), ec);
  std::filesystem::remove(tmp_of(dir_ / k_xmf_name), ec);
}

void ResultWriter::require_open() const {
  if (finished_) throw std::logic_error("ResultWriter used after finish()");
}

// A full disk shows up in whichever HDF5 call needed room; the message says which row or frame.
void ResultWriter::append_series(const SeriesRow& row) try {
  require_open();
  Impl& m = *impl_;
  if (rows_ == 0 && series_names_.empty()) {
    // Names are checked in full before any is kept, so a refused first row leaves the writer
    // waiting for a good one.
    std::vector<std::string> names;
    for (const auto& [name, value] : row) {
      if (name.empty() || name.find('/') != std::string::npos || name == ".")
        throw std::invalid_argument("series name '" + name + "' is empty or contains '/'");
      if (std::find(names.begin(), names.end(), name) != names.end())
        throw std::invalid_argument("series '" + name + "' appears twice in a row");
      names.push_back(name);
    }
    series_names_ = std::move(names);
    const hsize_t zero = 0, unlimited = H5S_UNLIMITED;
    h5::Handle space(H5Screate_simple(1, &zero, &unlimited), H5Sclose, "creating a series space");
    h5::Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "creating a property list");
    h5::check(H5Pset_chunk(dcpl, 1, &k_series_chunk), "setting the series chunk size");
    for (const std::string& name : series_names_)
      m.series_sets.emplace_back(H5Dcreate2(m.series, name.c_str(), H5T_NATIVE_DOUBLE, space,
                                            H5P_DEFAULT, dcpl, H5P_DEFAULT),
                                 H5Dclose, "creating series '" + name + "'");
  }
  if (row.size() != series_names_.size())
    throw std::invalid_argument("series row has " + std::to_string(row.size()) +
                                " values, the first row had " +
                                std::to_string(series_names_.size()));
  for (std::size_t k = 0; k < row.size(); ++k)
    if (row[k].first != series_names_[k])
      throw std::invalid_argument("series row names '" + row[k].first + "' where '" +
                                  series_names_[k] + "' was expected");
  const hsize_t new_size = rows_ + 1, start = rows_, one = 1;
  h5::Handle mem(H5Screate_simple(1, &one, nullptr), H5Sclose, "creating a dataspace");
  for (std::size_t k = 0; k < row.size(); ++k) {
    const std::string what = "appending to series '" + series_names_[k] + "'";
    hid_t d = m.series_sets[k];
    h5::check(H5Dset_extent(d, &new_size), what);
    h5::Handle file_space(H5Dget_space(d), H5Sclose, what);
    h5::check(H5Sselect_hyperslab(file_space, H5S_SELECT_SET, &start, nullptr, &one, nullptr),
              what);
    h5::check(H5Dwrite(d, H5T_NATIVE_DOUBLE, mem, file_space, H5P_DEFAULT, &row[k].second), what);
  }
  ++rows_;
} catch (const core::EnvironmentError& e) {
  throw core::EnvironmentError("writing series row " + std::to_string(rows_) + " to '" +
                               tmp_of(result_path()).string() + "': " + e.what());
}

void ResultWriter::write_frame(const core::System& s) try {
  require_open();
  const core::ParticleStore& p = s.particles;
  const std::size_t n = p.size();
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(),
            [&](std::uint32_t a, std::uint32_t b) { return p.id[a] < p.id[b]; });

  const std::string name = frame_group(frames_.size());
  h5::Handle g = h5::create_group(impl_->frames, name);
  h5::write_attr(g, "time", s.time);
  h5::write_attr(g, "step", static_cast<std::int64_t>(s.step));

  auto vec3 = [&](const char* field, const auto& cx, const auto& cy, const auto& cz) {
    std::vector<double> v(3 * n);
    for (std::size_t k = 0; k < n; ++k) {
      v[3 * k] = cx[order[k]];
      v[3 * k + 1] = cy[order[k]];
      v[3 * k + 2] = cz[order[k]];
    }
    const hsize_t dims[2] = {n, 3};
    h5::write_array<double>(g, field, v, dims);
  };
  auto scalar = [&](const char* field, const auto& column) {
    using T = std::decay_t<decltype(column[0])>;
    std::vector<T> v(n);
    for (std::size_t k = 0; k < n; ++k) v[k] = column[order[k]];
    h5::write_column(g, field, v);
  };
  vec3("position", p.x, p.y, p.z);
  if (writes("radius")) scalar("radius", p.radius);
  if (writes("velocity")) vec3("velocity", p.vx, p.vy, p.vz);
  if (writes("angular_velocity")) {
    if (p.rotation()) {
      vec3("angular_velocity", p.wx, p.wy, p.wz);
    } else {  // nothing in the scene spins (System::fit_columns stores no spin)
      const std::vector<double> zero(p.size(), 0.0);
      vec3("angular_velocity", zero, zero, zero);
    }
  }
  if (writes("material")) scalar("material", p.material);
  if (writes("id")) scalar("id", p.id);
  if (writes("plastic")) scalar("plastic", plastic_flags(s));
  if (writes("broken_bonds")) scalar("broken_bonds", broken_bond_counts(s));
  // XDMF readers differ on whether a Polyvertex topology may omit its connectivity; giving
  // it explicitly, once per particle count, satisfies all of them at 4 bytes per particle.
  Impl& m = *impl_;
  if (std::find(m.vertex_counts.begin(), m.vertex_counts.end(), n) == m.vertex_counts.end()) {
    if (!m.topology.valid()) m.topology = h5::create_group(m.file, "topology");
    std::vector<std::uint32_t> v(n);
    std::iota(v.begin(), v.end(), 0u);
    const hsize_t dims[2] = {n, 1};
    h5::write_array<std::uint32_t>(m.topology, "vertices_" + std::to_string(n), v, dims);
    m.vertex_counts.push_back(n);
  }
  frames_.push_back({name, s.time, n});
} catch (const core::EnvironmentError& e) {
  throw core::EnvironmentError("writing frame " + frame_group(frames_.size()) + " to '" +
                               tmp_of(result_path()).string() + "': " + e.what());
}

void ResultWriter::write_aperture_map(const std::string& name, const core::ApertureMap& map,
                                      double closure_stress) try {
  require_open();
  Impl& m = *impl_;
  if (!m.fracture.valid()) m.fracture = h5::create_group(m.file, "fracture");
  h5::Handle g = h5::create_group(m.fracture, name);
  const core::BinGrid& b = map.grid;
  for (const auto& [attr, v] : {std::pair{"x0", b.x0},
                                {"x1", b.x1},
                                {"y0", b.y0},
                                {"y1", b.y1},
                                {"closure_stress_Pa", closure_stress}})
    h5::write_attr(g, attr, v);
  const hsize_t dims[2] = {static_cast<hsize_t>(b.ny), static_cast<hsize_t>(b.nx)};
  h5::write_array<double>(g, "width", map.width, dims);
  h5::write_array<double>(g, "lower", map.lower, dims);
  h5::write_array<double>(g, "upper", map.upper, dims);
} catch (const core::EnvironmentError& e) {
  throw core::EnvironmentError("writing /fracture/" + name + " to '" +
                               tmp_of(result_path()).string() + "': " + e.what());
}

void ResultWriter::write_cell_roles(std::span<const core::CellRole> role_by_id) try {
  require_open();
  Impl& m = *impl_;
  if (!m.fracture.valid()) m.fracture = h5::create_group(m.file, "fracture");
  std::vector<std::uint8_t> v(role_by_id.size());
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = static_cast<std::uint8_t>(role_by_id[k]);
  h5::write_column(m.fracture, "role_by_id", v);
} catch (const core::EnvironmentError& e) {
  throw core::EnvironmentError("writing /fracture/role_by_id to '" +
                               tmp_of(result_path()).string() + "': " + e.what());
}

void ResultWriter::flush() {
  require_open();
  h5::check(H5Fflush(impl_->file, H5F_SCOPE_GLOBAL), "flushing the result file");
}

void ResultWriter::finish(const core::System& s, const AttributeList& summary) {
  require_open();
  Impl& m = *impl_;
  {
    h5::Handle g = h5::create_group(m.file, "cracks");
    h5::write_attr(g, "mode_codes", "1 tensile, 2 shear, 3 ductile");
    const std::size_t nc = s.cracks.size();
    std::vector<double> t(nc), pos(3 * nc);
    std::vector<std::uint8_t> mode(nc);
    std::vector<std::uint32_t> ii(nc), jj(nc);
    for (std::size_t k = 0; k < nc; ++k) {
      const core::Crack& c = s.cracks[k];
      t[k] = c.time;
      std::copy(c.position.begin(), c.position.end(), pos.begin() + 3 * k);
      mode[k] = static_cast<std::uint8_t>(c.mode);
      ii[k] = c.id_i;
      jj[k] = c.id_j;
    }
    h5::write_column(g, "time", t);
    const hsize_t dims[2] = {nc, 3};
    h5::write_array<double>(g, "position", pos, dims);
    h5::write_column(g, "mode", mode);
    h5::write_column(g, "id_i", ii);
    h5::write_column(g, "id_j", jj);
  }
  {
    h5::Handle g = h5::create_group(m.file, "summary", true);
    h5::write_attribute_list(g, summary);
  }
  // Children before the file, each close checked: the file's close flushes the metadata, so a
  // full disk often shows only there, and it must not pass unseen in the destructor.
  const std::string of = " of '" + tmp_of(result_path()).string() + "'";
  for (std::size_t k = 0; k < m.series_sets.size(); ++k)
    m.series_sets[k].close_checked("closing series '" + series_names_[k] + "'" + of);
  m.series_sets.clear();
  m.series.close_checked("closing /series" + of);
  m.frames.close_checked("closing /frames" + of);
  m.topology.close_checked("closing /topology" + of);
  m.fracture.close_checked("closing /fracture" + of);
  m.file.close_checked("closing the result file '" + tmp_of(result_path()).string() + "'");

  // result.h5 goes into place before result.xmf: the xmf only points into the h5, so it must
  // never be there without it (and a result.h5 whose xmf failed still holds the whole run).
  const std::filesystem::path xmf_tmp = tmp_of(xdmf_path());
  core::write_new_file(xmf_tmp, xdmf_text());
  core::rename_file(tmp_of(result_path()), result_path());
  core::rename_file(xmf_tmp, xdmf_path());
  finished_ = true;
  impl_.reset();
}

std::string ResultWriter::xdmf_text() const {
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n"
    << "<Xdmf Version=\"3.0\">\n"
    << "  <Domain>\n"
    << "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  struct Field {
    const char* name;
    const char* type;  // Scalar or Vector
    const char* number;
    int precision;
  };
  static constexpr std::array<Field, 7> fields = {{{"radius", "Scalar", "Float", 8},
                                                   {"velocity", "Vector", "Float", 8},
                                                   {"angular_velocity", "Vector", "Float", 8},
                                                   {"material", "Scalar", "UInt", 4},
                                                   {"id", "Scalar", "UInt", 4},
                                                   {"plastic", "Scalar", "UChar", 1},
                                                   {"broken_bonds", "Scalar", "UInt", 4}}};
  auto item = [&](const FrameInfo& f, const char* field, bool vector, const char* number,
                  int precision) {
    x << "          <DataItem Dimensions=\"" << f.particles << (vector ? " 3" : "")
      << "\" NumberType=\"" << number << "\" Precision=\"" << precision << "\" Format=\"HDF\">"
      << k_h5_name << ":/frames/" << f.group << "/" << field << "</DataItem>\n";
  };
  for (const FrameInfo& f : frames_) {
    x << "      <Grid Name=\"frame_" << f.group << "\" GridType=\"Uniform\">\n"
      << "        <Time Value=\"" << exact(f.time) << "\"/>\n"
      << "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << f.particles
      << "\" NodesPerElement=\"1\">\n"
      << "          <DataItem Dimensions=\"" << f.particles
      << " 1\" NumberType=\"UInt\" Precision=\"4\" Format=\"HDF\">" << k_h5_name
      << ":/topology/vertices_" << f.particles << "</DataItem>\n"
      << "        </Topology>\n"
      << "        <Geometry GeometryType=\"XYZ\">\n";
    item(f, "position", true, "Float", 8);
    x << "        </Geometry>\n";
    for (const Field& fd : fields) {
      if (!writes(fd.name)) continue;
      const bool vector = std::string_view(fd.type) == "Vector";
      x << "        <Attribute Name=\"" << fd.name << "\" AttributeType=\"" << fd.type
        << "\" Center=\"Node\">\n";
      item(f, fd.name, vector, fd.number, fd.precision);
      x << "        </Attribute>\n";
    }
    x << "      </Grid>\n";
  }
  x << "    </Grid>\n"
    << "  </Domain>\n"
    << "</Xdmf>\n";
  return x.str();
}

const std::vector<std::string>& ResultWriter::frame_field_names() {
  static const std::vector<std::string> names{"radius", "velocity", "angular_velocity", "material",
                                              "id",     "plastic",  "broken_bonds"};
  return names;
}

void ResultWriter::set_frame_fields(const std::vector<std::string>& fields) {
  for (const auto& f : fields)
    if (std::find(frame_field_names().begin(), frame_field_names().end(), f) ==
        frame_field_names().end())
      throw std::invalid_argument("unknown frame field '" + f + "'");
  frame_fields_ = fields;
}

bool ResultWriter::writes(std::string_view field) const {
  return std::find(frame_fields_.begin(), frame_fields_.end(), field) != frame_fields_.end();
}

}  // namespace fracdem::io
