// Result file and checkpoints (DESIGN §7; issue Step 3, output and resume tests).
// The result file is read back with the plain HDF5 C API, not through the writer's helpers, so
// a mistake in those helpers cannot cancel out; numbers must come back exactly (HDF5 stores
// native doubles). A resumed run must match the uninterrupted one bit for bit.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>
#include <regex>
#include <sstream>

#include "core/io/checkpoint.hpp"
#include "core/io/h5_util.hpp"
#include "core/io/output_h5.hpp"
#include "core/step/yield_flag.hpp"
#include "physics_util.hpp"
#include "test_util.hpp"

using namespace fracdem;
using namespace fracdem::test;
namespace fs = std::filesystem;

namespace {

using fracdem::test::ScratchDir;

// --- minimal readers on the raw C API ---------------------------------------------------------

struct File {
  hid_t id;
  explicit File(const fs::path& p) : id(H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT)) {}
  ~File() {
    if (id >= 0) H5Fclose(id);
  }
};

std::vector<hsize_t> dims_of(hid_t file, const std::string& path) {
  const hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  EXPECT_GE(d, 0) << path;
  if (d < 0) return {};
  const hid_t sp = H5Dget_space(d);
  std::vector<hsize_t> dims(static_cast<std::size_t>(H5Sget_simple_extent_ndims(sp)));
  H5Sget_simple_extent_dims(sp, dims.data(), nullptr);
  H5Sclose(sp);
  H5Dclose(d);
  return dims;
}

template <class T>
std::vector<T> read(hid_t file, const std::string& path, hid_t type) {
  hsize_t count = 1;
  for (hsize_t d : dims_of(file, path)) count *= d;
  std::vector<T> v(count);
  const hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  if (count > 0) {
    EXPECT_GE(H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0) << path;
  }
  H5Dclose(d);
  return v;
}

std::vector<double> read_f64(hid_t f, const std::string& p) {
  return read<double>(f, p, H5T_NATIVE_DOUBLE);
}
std::vector<std::uint32_t> read_u32(hid_t f, const std::string& p) {
  return read<std::uint32_t>(f, p, H5T_NATIVE_UINT32);
}
std::vector<std::uint8_t> read_u8(hid_t f, const std::string& p) {
  return read<std::uint8_t>(f, p, H5T_NATIVE_UINT8);
}

double attr_f64(hid_t file, const std::string& obj, const std::string& name) {
  double v = -1;
  const hid_t a = H5Aopen_by_name(file, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  EXPECT_GE(a, 0) << obj << " " << name;
  H5Aread(a, H5T_NATIVE_DOUBLE, &v);
  H5Aclose(a);
  return v;
}

std::int64_t attr_i64(hid_t file, const std::string& obj, const std::string& name) {
  std::int64_t v = -1;
  const hid_t a = H5Aopen_by_name(file, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  EXPECT_GE(a, 0) << obj << " " << name;
  H5Aread(a, H5T_NATIVE_INT64, &v);
  H5Aclose(a);
  return v;
}

// Fixed-length string stored in an attribute (obj_is_dataset = false) or scalar dataset.
std::string read_string(hid_t file, const std::string& obj, const std::string& name) {
  const bool dataset = name.empty();
  const hid_t h = dataset
                      ? H5Dopen2(file, obj.c_str(), H5P_DEFAULT)
                      : H5Aopen_by_name(file, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  EXPECT_GE(h, 0) << obj << " " << name;
  const hid_t t = dataset ? H5Dget_type(h) : H5Aget_type(h);
  std::string s(H5Tget_size(t), '\0');
  if (dataset)
    H5Dread(h, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data());
  else
    H5Aread(h, t, s.data());
  H5Tclose(t);
  dataset ? H5Dclose(h) : H5Aclose(h);
  s.resize(s.find_last_not_of('\0') + 1);
  return s;
}

bool link_exists(hid_t file, const std::string& path) {
  // H5Lexists needs every intermediate group to exist, so walk the path.
  std::string prefix;
  std::stringstream ss(path);
  for (std::string part; std::getline(ss, part, '/');) {
    if (part.empty()) continue;
    prefix += "/" + part;
    if (H5Lexists(file, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
  }
  return true;
}

// --- scenes -----------------------------------------------------------------------------------

// A small scene with everything a frame shows: two materials, a bond, a plastic contact, two
// cracks, particles reordered by the neighbour search so that storage order != id order.
core::System small_scene() {
  core::System s =
      make_system({elastic_material(1e5, 5e4, 0.3), elastic_material(2e5, 1e5, 0.3)}, 1e-4, 0.05);
  core::BondModel b;
  b.material_a = b.material_b = 1;
  b.kn_bar = 1e11;
  b.ks_bar = 5e10;
  b.gap_tolerance = 0.01;
  s.materials.bond_models = {b};
  const double r = 1e-3;
  // Ids run along x from high to low Morton keys, so the reorder must permute them.
  for (int k = 0; k < 12; ++k)
    s.particles.add(0.02 - 2 * r * k, 2e-4 * (k % 3), 0.0, r * (1 + 0.01 * k), 2650,
                    k >= 10 ? 1u : 0u);
  for (std::size_t k = 0; k < s.particles.size(); ++k) {
    s.particles.vx[k] = 0.1 * static_cast<double>(k) - 0.3;
    s.particles.vy[k] = 1.0 / (1.0 + static_cast<double>(k));
    s.particles.vz[k] = -0.01 * static_cast<double>(k);
    s.particles.wz[k] = 3.0 * static_cast<double>(k);
  }
  EXPECT_EQ(core::install_bonds(s), 1u);
  s.prepare();
  return s;
}

// Per-id copies of what a frame must hold.
struct FrameExpect {
  std::vector<double> position, velocity, radius;
  std::vector<std::uint32_t> material, id;
};

FrameExpect expected_frame(const core::System& s) {
  const auto& p = s.particles;
  FrameExpect e;
  for (core::ParticleId id = 0; id < p.next_id(); ++id) {
    const std::size_t k = index_of(s, id);
    e.position.insert(e.position.end(), {p.x[k], p.y[k], p.z[k]});
    e.velocity.insert(e.velocity.end(), {p.vx[k], p.vy[k], p.vz[k]});
    e.radius.push_back(p.radius[k]);
    e.material.push_back(p.material[k]);
    e.id.push_back(id);
  }
  return e;
}

TEST(Output, RoundTripIsExact) {
  ScratchDir dir("output_roundtrip");
  core::System s = small_scene();
  // Storage order must differ from id order, or sorting by id would be untested.
  bool permuted = false;
  for (std::size_t k = 0; k < s.particles.size(); ++k) permuted |= s.particles.id[k] != k;
  ASSERT_TRUE(permuted);

  ASSERT_GT(s.pairs.size(), 0u);
  ASSERT_EQ(s.bonds.size(), 1u);
  s.cracks.push_back({1.5e-3, {0.1, 0.2, 0.3}, core::CrackMode::tensile, 3, 4});
  s.cracks.push_back({2.5e-3, {-0.1, 1.0 / 3.0, 0.0}, core::CrackMode::shear, 4, 7});

  const std::string case_text = "[simulation]\ndt = \"1 us\"\n# ü and a \"quote\"\n";
  io::RunMeta meta{"0.1.0", "abc1234", "scalar", 2, 1.25e-6, "double", ""};
  std::vector<FrameExpect> frames;
  std::vector<std::vector<core::ParticleId>> plastic_ids;
  std::vector<double> frame_times;
  std::vector<io::SeriesRow> rows;
  {
    io::ResultWriter w(dir.path, case_text, meta);
    // A refused first row must not fix the names.
    EXPECT_THROW(w.append_series({{"time", 0.0}, {"wall/top", 1.0}}), std::invalid_argument);
    for (int out = 0; out < 3; ++out) {
      s.dt = 1e-7;
      for (int k = 0; k < 5; ++k) s.advance();
      s.update_energy();
      io::SeriesRow row = io::standard_series(s);
      row.emplace_back("custom", 1.0 / 7.0 + out);
      w.append_series(row);
      rows.push_back(row);
      if (out != 1) {
        // Plastic marks: a contact with plastic overlap, a yielded bond (set here because the
        // contact law clears the history of pairs that are not touching).
        // The frame shows the sticky flag, which only shale (material 1, the bonding one)
        // gets: the contact's particles are marked only where they are material 1.
        // The scene has no plasticity, so it stores no plastic state: give it the columns.
        s.pairs.set_plastic(true);
        s.bonds.set_plastic(true);
        s.pairs.u_p[0] = 1e-7;
        s.bonds.up_s[0] = 2e-9;
        const auto shale = core::shale_materials(s.materials);
        core::mark_yielded_contacts(s.particles, s.pairs, shale);
        core::mark_yielded_bonds(s.particles, s.bonds, {}, shale);
        std::vector<core::ParticleId> marked;
        for (std::uint32_t k : {s.pairs.i[0], s.pairs.j[0], s.bonds.i[0], s.bonds.j[0]})
          if (s.particles.material[k] == 1) marked.push_back(s.particles.id[k]);
        plastic_ids.push_back(marked);
        w.write_frame(s);
        frames.push_back(expected_frame(s));
        frame_times.push_back(s.time);
      }
    }
    EXPECT_THROW(w.append_series({{"time", 0.0}}), std::invalid_argument);
    io::SeriesRow renamed = rows.back();
    renamed[1].first = "not_step";
    EXPECT_THROW(w.append_series(renamed), std::invalid_argument);
    w.finish(
        s,
        {{"porosity", 0.375}, {"steps", std::int64_t{15}}, {"status", std::string("completed")}});
    EXPECT_THROW(w.write_frame(s), std::logic_error);
  }
  ASSERT_TRUE(fs::exists(dir.path / "result.h5"));
  ASSERT_TRUE(fs::exists(dir.path / "result.xmf"));
  EXPECT_FALSE(fs::exists(dir.path / "result.h5.tmp"));
  EXPECT_FALSE(fs::exists(dir.path / "result.xmf.tmp"));

  File f(dir.path / "result.h5");
  ASSERT_GE(f.id, 0);
  EXPECT_EQ(read_string(f.id, "/case", ""), case_text);
  EXPECT_EQ(read_string(f.id, "/meta", "version"), "0.1.0");
  EXPECT_EQ(read_string(f.id, "/meta", "git_revision"), "abc1234");
  EXPECT_EQ(read_string(f.id, "/meta", "kernel"), "scalar");
  EXPECT_EQ(read_string(f.id, "/meta", "precision"), "double");
  EXPECT_EQ(attr_i64(f.id, "/meta", "threads"), 2);
  EXPECT_EQ(attr_f64(f.id, "/meta", "dt"), 1.25e-6);

  // Series: every name of the row, each with one value per row, exactly.
  for (std::size_t c = 0; c < rows[0].size(); ++c) {
    const std::vector<double> v = read_f64(f.id, "/series/" + rows[0][c].first);
    ASSERT_EQ(v.size(), rows.size()) << rows[0][c].first;
    for (std::size_t r = 0; r < rows.size(); ++r) EXPECT_EQ(v[r], rows[r][c].second);
  }
  EXPECT_EQ(read_f64(f.id, "/series/time")[2], s.time);
  EXPECT_GT(read_f64(f.id, "/series/energy_kinetic")[0], 0.0);

  // Frames, in id order.
  for (std::size_t fr = 0; fr < frames.size(); ++fr) {
    char name[32];
    std::snprintf(name, sizeof name, "/frames/%06zu/", fr);
    const std::string g = name;
    const FrameExpect& e = frames[fr];
    EXPECT_EQ(dims_of(f.id, g + "position"), (std::vector<hsize_t>{12, 3}));
    EXPECT_EQ(read_f64(f.id, g + "position"), e.position);
    EXPECT_EQ(read_f64(f.id, g + "velocity"), e.velocity);
    EXPECT_EQ(read_f64(f.id, g + "radius"), e.radius);
    EXPECT_EQ(read_u32(f.id, g + "material"), e.material);
    EXPECT_EQ(read_u32(f.id, g + "id"), e.id);
    EXPECT_EQ(attr_f64(f.id, g, "time"), frame_times[fr]);
    const std::vector<std::uint8_t> plastic = read_u8(f.id, g + "plastic");
    const std::vector<std::uint32_t> broken = read_u32(f.id, g + "broken_bonds");
    ASSERT_EQ(plastic.size(), 12u);
    ASSERT_EQ(broken.size(), 12u);
    for (core::ParticleId id = 0; id < 12; ++id) {
      const auto& marked = plastic_ids[fr];
      const bool want = std::find(marked.begin(), marked.end(), id) != marked.end();
      EXPECT_EQ(plastic[id], want ? 1 : 0) << "id " << id;
      EXPECT_EQ(broken[id], id == 4 ? 2u : (id == 3 || id == 7) ? 1u : 0u) << "id " << id;
    }
  }
  EXPECT_FALSE(link_exists(f.id, "/frames/000002"));

  EXPECT_EQ(read_f64(f.id, "/cracks/time"), (std::vector<double>{1.5e-3, 2.5e-3}));
  EXPECT_EQ(read_f64(f.id, "/cracks/position"),
            (std::vector<double>{0.1, 0.2, 0.3, -0.1, 1.0 / 3.0, 0.0}));
  EXPECT_EQ(read_u8(f.id, "/cracks/mode"), (std::vector<std::uint8_t>{1, 2}));
  EXPECT_EQ(read_u32(f.id, "/cracks/id_i"), (std::vector<std::uint32_t>{3, 4}));
  EXPECT_EQ(read_u32(f.id, "/cracks/id_j"), (std::vector<std::uint32_t>{4, 7}));

  EXPECT_EQ(attr_f64(f.id, "/summary", "porosity"), 0.375);
  EXPECT_EQ(attr_i64(f.id, "/summary", "steps"), 15);
  EXPECT_EQ(read_string(f.id, "/summary", "status"), "completed");

  // XDMF: one grid per frame, at the frame's time; every data item names a dataset of the
  // result file (by the relative name) with the stated shape.
  std::ifstream in(dir.path / "result.xmf");
  const std::string xmf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(xmf.find("<Xdmf Version=\"3.0\">"), std::string::npos);
  EXPECT_NE(xmf.find("CollectionType=\"Temporal\""), std::string::npos);
  const std::regex time_re("<Time Value=\"([^\"]+)\"");
  std::vector<double> times;
  for (auto it = std::sregex_iterator(xmf.begin(), xmf.end(), time_re);
       it != std::sregex_iterator(); ++it)
    times.push_back(std::stod((*it)[1]));
  EXPECT_EQ(times, frame_times);
  const std::regex item_re("<DataItem Dimensions=\"([0-9 ]+)\"[^>]*>([^<]+)</DataItem>");
  std::size_t items = 0;
  for (auto it = std::sregex_iterator(xmf.begin(), xmf.end(), item_re);
       it != std::sregex_iterator(); ++it) {
    const std::string ref = (*it)[2];
    const auto colon = ref.find(':');
    ASSERT_NE(colon, std::string::npos) << ref;
    EXPECT_EQ(ref.substr(0, colon), "result.h5");
    const std::string path = ref.substr(colon + 1);
    ASSERT_TRUE(link_exists(f.id, path)) << path;
    std::vector<hsize_t> want;
    std::stringstream ds((*it)[1]);
    for (hsize_t d; ds >> d;) want.push_back(d);
    EXPECT_EQ(dims_of(f.id, path), want) << path;
    ++items;
  }
  // Connectivity, position, radius, velocity, angular velocity, material, id, plastic,
  // broken_bonds.
  EXPECT_EQ(items, 9 * frames.size());
  std::vector<std::uint32_t> vertices(12);
  std::iota(vertices.begin(), vertices.end(), 0u);
  EXPECT_EQ(read_u32(f.id, "/topology/vertices_12"), vertices);
}

TEST(Output, InterruptedWriterLeavesNoCompleteLookingFile) {
  ScratchDir dir("output_interrupted");
  // A finished result from an earlier run in the same directory must not survive either: it
  // would pass for this run's.
  { std::ofstream(dir.path / "result.h5") << "stale"; }
  core::System s = small_scene();
  {
    io::ResultWriter w(dir.path, "case", io::RunMeta{});
    w.append_series(io::standard_series(s));
    w.write_frame(s);
    w.flush();
    EXPECT_TRUE(fs::exists(dir.path / "result.h5.tmp"));
    EXPECT_FALSE(fs::exists(dir.path / "result.h5"));
  }
  EXPECT_FALSE(fs::exists(dir.path / "result.h5"));
  EXPECT_FALSE(fs::exists(dir.path / "result.xmf"));
  EXPECT_FALSE(fs::exists(dir.path / "result.h5.tmp"));
  EXPECT_FALSE(fs::exists(dir.path / "result.xmf.tmp"));
}

TEST(Output, FramesHoldOnlyTheChosenFields) {
  ScratchDir dir("output_fields");
  core::System s = small_scene();
  {
    io::ResultWriter w(dir.path, "case", io::RunMeta{});
    w.set_frame_fields({"radius", "plastic"});
    w.write_frame(s);
    w.finish(s, {});
    EXPECT_THROW(
        io::ResultWriter(dir.path / "other", "case", io::RunMeta{}).set_frame_fields({"velocty"}),
        std::invalid_argument);
  }
  namespace h5 = fracdem::io::h5;
  const h5::Handle f = h5::open_file_readonly(dir.path / "result.h5");
  const h5::Handle frames = h5::open_group(f, "frames");
  const h5::Handle g = h5::open_group(frames, "000000");
  EXPECT_TRUE(h5::exists(g, "position"));
  EXPECT_TRUE(h5::exists(g, "radius"));
  EXPECT_TRUE(h5::exists(g, "plastic"));
  EXPECT_FALSE(h5::exists(g, "velocity"));
  EXPECT_FALSE(h5::exists(g, "id"));
  std::ifstream x(dir.path / "result.xmf");
  const std::string xmf((std::istreambuf_iterator<char>(x)), std::istreambuf_iterator<char>());
  EXPECT_NE(xmf.find("/radius<"), std::string::npos);
  EXPECT_EQ(xmf.find("/velocity<"), std::string::npos) << "XDMF names a dataset not written";
}

TEST(Output, IoErrorsAreExceptionsThatNameTheFile) {
  ScratchDir dir("output_errors");
  const fs::path blocker = dir.path / "not_a_dir";
  { std::ofstream(blocker) << "x"; }
  try {
    io::ResultWriter w(blocker / "run", "case", io::RunMeta{});
    ADD_FAILURE() << "a writer below a regular file was created";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not_a_dir"), std::string::npos) << e.what();
  }
  core::System s = small_scene();
  try {
    io::read_checkpoint(dir.path / "missing.h5", s);
    ADD_FAILURE() << "reading a missing checkpoint succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.h5"), std::string::npos) << e.what();
  }
  try {
    io::read_checkpoint(blocker, s);
    ADD_FAILURE() << "reading a text file as a checkpoint succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not_a_dir"), std::string::npos) << e.what();
  }
}

// apps/fracdem_plot.py on a finished run: the few multi-series figures (energy budget, bonds,
// convergence; walls when there are walls), not one PNG per series as before, and a refusal
// (non-zero exit) on a run that did not finish.
TEST(Output, PlotScriptDrawsEverySeries) {
  if (std::system("/usr/bin/python3 -c 'import h5py, matplotlib' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "system Python lacks h5py or matplotlib (python3-h5py, python3-matplotlib)";
  const fs::path script = fs::path(FRACDEM_SOURCE_DIR) / "apps/fracdem_plot.py";
  ASSERT_TRUE(fs::exists(script)) << script;
  ScratchDir dir("output_plot");
  core::System s = small_scene();
  io::SeriesRow first;
  {
    io::ResultWriter w(dir.path, "case", io::RunMeta{});
    for (int out = 0; out < 4; ++out) {
      s.dt = 1e-7;
      s.advance();
      s.update_energy();
      w.append_series(io::standard_series(s));
    }
    first = io::standard_series(s);
    w.finish(s, {});
  }
  const std::string cmd = "/usr/bin/python3 " + script.string() + " " + dir.path.string();
  ASSERT_EQ(std::system((cmd + " >/dev/null").c_str()), 0) << cmd;
  const std::vector<std::string> figures{"energy.png", "bonds.png", "convergence.png", "walls.png"};
  for (const auto& f : figures)
    if (f != "walls.png" || !s.walls.empty()) {
      EXPECT_TRUE(fs::exists(dir.path / f)) << f;
    }
  // The series "bonds" shares its name with the bonds figure; every other per-series PNG is gone.
  for (const auto& [name, value] : first)
    if (std::find(figures.begin(), figures.end(), name + ".png") == figures.end()) {
      EXPECT_FALSE(fs::exists(dir.path / (name + ".png"))) << name;
    }
  EXPECT_FALSE(fs::exists(dir.path / "energies.png"));

  ScratchDir unfinished("output_plot_unfinished");
  io::ResultWriter open_writer(unfinished.path, "case", io::RunMeta{});
  const std::string cmd2 = "/usr/bin/python3 " + script.string() + " " + unfinished.path.string();
  EXPECT_NE(std::system((cmd2 + " >/dev/null 2>&1").c_str()), 0);
}

// --- resume -----------------------------------------------------------------------------------

// A periodic granular layer between a fixed floor and a servo-controlled roof, with friction,
// local damping and gravity, moving grains, one strong bond and one weak bond that breaks
// early (so the checkpoint carries a crack), a stirrer with prescribed velocity and an
// external load. The skin is
// small so that the neighbour list is rebuilt (with Morton reorders) in both halves of the run.
core::System resume_scene() {
  const double r = 0.5e-3, a = 1.998 * r;  // slightly overlapping: contacts from the start
  const int nx = 4, ny = 4, nz = 4;
  core::Material grain = elastic_material(1e5, 5e4, 0.5);
  grain.damping = 0.1;
  core::Material strong = grain, weak = grain;
  strong.name = "strong";
  weak.name = "weak";
  core::System s = make_system({grain, strong, weak}, 0.01 * r);
  s.domain.lo = {0, 0, -0.01};
  s.domain.hi = {nx * a, ny * a, 0.02};
  s.domain.periodic_x = s.domain.periodic_y = true;
  core::BondModel sb, wb;
  sb.material_a = sb.material_b = 1;
  sb.kn_bar = 2e5 / (M_PI * r * r);
  sb.ks_bar = sb.kn_bar / 2;
  sb.gap_tolerance = 0.05;
  wb = sb;
  wb.material_a = wb.material_b = 2;
  wb.tensile_strength = 5e4;
  wb.cohesion = 5e4;
  s.materials.bond_models = {sb, wb};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> jitter(-0.05, 0.05);
  for (int iz = 0; iz < nz; ++iz)
    for (int iy = 0; iy < ny; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        std::uint32_t mat = 0;
        if (iz == 0 && iy == 0 && ix <= 1) mat = 1;
        if (iz == 2 && iy == 2 && (ix == 1 || ix == 2)) mat = 2;
        const std::size_t k =
            s.particles.add((ix + 0.5) * a, (iy + 0.5) * a, r + a * iz, r, 2650, mat);
        s.particles.vx[k] = jitter(rng);
        s.particles.vy[k] = jitter(rng);
        s.particles.vz[k] = jitter(rng);
        if (mat == 2) s.particles.vx[k] = ix == 1 ? -0.2 : 0.2;  // pulls the weak bond apart
        if (iz == nz - 1 && iy == 1 && ix == 0) {
          // A stirrer ploughing through the top layer keeps the pack moving (and the
          // neighbour list rebuilding) after the damping has settled the rest.
          s.particles.flags[k] = core::k_prescribed_velocity;
          s.particles.vx[k] = 0.02;
          s.particles.vy[k] = s.particles.vz[k] = 0.0;
        }
      }
  s.gravity = {0, 0, -9.81};
  // A load named by id: it reaches its particle through the System's id -> index map, which a
  // resumed run must rebuild in the saved order.
  s.loads.push_back({37, {2e-4, -1e-4, 0}, {0, 0, 1e-8}});
  core::Wall floor, roof;
  floor.name = "floor";
  floor.normal = {0, 0, 1};
  floor.friction = 0.3;
  roof.name = "roof";
  roof.point = {0, 0, r + a * (nz - 1) + 1.02 * r};
  roof.normal = {0, 0, -1};
  roof.friction = 0.3;
  roof.motion = core::WallMotion::servo;
  roof.area = floor.area = nx * a * ny * a;
  roof.target_stress = 2e3;
  roof.max_speed = 0.05;
  s.walls = {floor, roof};
  EXPECT_EQ(core::install_bonds(s), 2u);
  return s;
}

void start(core::System& s) {
  s.prepare();
  s.dt = 0.3 * core::critical_time_step(s);
}

// Bit patterns, not values: a resume promises the same bits (-0.0 against 0.0 is a
// difference), which is why clang-tidy's suspicious-memory-comparison is silenced here.
template <class T, class A>
bool same_bits(const std::vector<T, A>& a, const std::vector<T, A>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

template <class T>
bool same_bits(const T& a, const T& b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;  // NOLINT(bugprone-suspicious-memory-comparison)
}

// A state column in its storage (double, or float in precision "float").
bool same_bits(const core::StateColumn& a, const core::StateColumn& b) {
  return a.single() == b.single() && same_bits(a.doubles(), b.doubles()) &&
         same_bits(a.floats(), b.floats());
}

// Every particle column (padding included), enumerated by the store itself so that a column
// added later is compared without editing this test.
void expect_same_particles(core::ParticleStore& a, core::ParticleStore& b) {
  std::vector<core::AlignedVector<double>*> da, db;
  std::vector<core::AlignedVector<std::uint32_t>*> ua, ub;
  a.for_each_column([&](auto& c) { da.push_back(&c); }, [&](auto& c) { ua.push_back(&c); });
  b.for_each_column([&](auto& c) { db.push_back(&c); }, [&](auto& c) { ub.push_back(&c); });
  for (std::size_t c = 0; c < da.size(); ++c)
    EXPECT_TRUE(same_bits(*da[c], *db[c])) << "double column " << c;
  for (std::size_t c = 0; c < ua.size(); ++c)
    EXPECT_TRUE(same_bits(*ua[c], *ub[c])) << "uint32 column " << c;
  EXPECT_EQ(a.size(), b.size());
  EXPECT_EQ(a.next_id(), b.next_id());
}

void expect_same_bonds(core::BondList& a, core::BondList& b) {
  std::vector<core::AlignedVector<std::uint32_t>*> ua, ub;
  std::vector<core::AlignedVector<std::int8_t>*> ia, ib;
  std::vector<core::AlignedVector<double>*> da, db;
  std::vector<core::AlignedVector<float>*> fa, fb;  // state stored in float
  auto into = [](auto& out) { return [&out](auto& c) { out.push_back(&c); }; };
  auto into_real = [](auto& d, auto& f) {
    return [&d, &f](auto& c) {
      if constexpr (std::is_same_v<std::decay_t<decltype(c)>, core::AlignedVector<float>>)
        f.push_back(&c);
      else
        d.push_back(&c);
    };
  };
  a.for_each_column(into(ua), into(ia), into_real(da, fa));
  b.for_each_column(into(ub), into(ib), into_real(db, fb));
  ASSERT_EQ(da.size(), db.size());
  ASSERT_EQ(fa.size(), fb.size());
  for (std::size_t c = 0; c < ua.size(); ++c) EXPECT_TRUE(same_bits(*ua[c], *ub[c])) << c;
  for (std::size_t c = 0; c < ia.size(); ++c) EXPECT_TRUE(same_bits(*ia[c], *ib[c])) << c;
  for (std::size_t c = 0; c < da.size(); ++c) EXPECT_TRUE(same_bits(*da[c], *db[c])) << c;
  for (std::size_t c = 0; c < fa.size(); ++c) EXPECT_TRUE(same_bits(*fa[c], *fb[c])) << c;
}

void expect_same_state(core::System& a, core::System& b) {
  expect_same_particles(a.particles, b.particles);
  const core::PairList &pa = a.pairs, &pb = b.pairs;
  EXPECT_TRUE(same_bits(pa.i, pb.i) && same_bits(pa.j, pb.j) && same_bits(pa.sx, pb.sx) &&
              same_bits(pa.sy, pb.sy) && same_bits(pa.active, pb.active));
  EXPECT_TRUE(same_bits(pa.fs_x, pb.fs_x) && same_bits(pa.fs_y, pb.fs_y) &&
              same_bits(pa.fs_z, pb.fs_z) && same_bits(pa.u_p, pb.u_p));
  expect_same_bonds(a.bonds, b.bonds);
  ASSERT_EQ(a.walls.size(), b.walls.size());
  for (std::size_t k = 0; k < a.walls.size(); ++k) {
    const core::Wall &wa = a.walls[k], &wb = b.walls[k];
    EXPECT_TRUE(same_bits(wa.point, wb.point) && same_bits(wa.velocity, wb.velocity) &&
                same_bits(wa.force, wb.force) && same_bits(wa.displacement, wb.displacement) &&
                same_bits(wa.moved_since_build, wb.moved_since_build))
        << wa.name;
    EXPECT_TRUE(same_bits(wa.stress, wb.stress) &&
                same_bits(wa.contact_stiffness, wb.contact_stiffness))
        << wa.name;
    EXPECT_EQ(wa.idx, wb.idx);
    EXPECT_EQ(wa.fs_x, wb.fs_x);
    EXPECT_EQ(wa.fs_z, wb.fs_z);
  }
  EXPECT_TRUE(same_bits(a.energy, b.energy));
  EXPECT_TRUE(same_bits(a.time, b.time));
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.bonds_broken, b.bonds_broken);
  EXPECT_EQ(a.cracks.size(), b.cracks.size());
  EXPECT_EQ(a.neighbors.rebuild_count(), b.neighbors.rebuild_count());
  EXPECT_TRUE(same_bits(a.dfx, b.dfx) && same_bits(a.dfy, b.dfy) && same_bits(a.dfz, b.dfz) &&
              same_bits(a.dtx, b.dtx) && same_bits(a.dty, b.dty) && same_bits(a.dtz, b.dtz));
  EXPECT_TRUE(same_bits(a.force_sums.contact, b.force_sums.contact) &&
              same_bits(a.force_sums.bond, b.force_sums.bond));
  EXPECT_EQ(a.force_sums.contacts, b.force_sums.contacts);
  EXPECT_EQ(a.force_sums.bonds, b.force_sums.bonds);
}

TEST(Checkpoint, ResumedRunIsBitwiseIdentical) {
  ScratchDir dir("checkpoint_resume");
  constexpr int n_half = 2000;
  core::System whole = resume_scene();
  start(whole);
  for (int k = 0; k < 2 * n_half; ++k) whole.advance();

  const fs::path ckpt = dir.path / "state.h5";
  std::size_t builds_at_checkpoint = 0;
  {
    core::System first = resume_scene();
    start(first);
    for (int k = 0; k < n_half; ++k) first.advance();
    // The checkpoint must carry every kind of state, or the comparison proves little.
    std::size_t touching = 0, sheared = 0;
    for (std::size_t k = 0; k < first.pairs.size(); ++k) {
      touching += first.pairs.active[k];
      sheared += first.pairs.fs_x[k] != 0 || first.pairs.fs_y[k] != 0;
    }
    EXPECT_GT(touching, 10u);
    EXPECT_GT(sheared, 0u);
    EXPECT_EQ(first.bonds.size(), 1u);
    EXPECT_EQ(first.cracks.size(), 1u);
    EXPECT_FALSE(first.walls[0].idx.empty());
    EXPECT_NE(first.walls[1].displacement[2], 0.0);
    EXPECT_GT(first.energy.damping, 0.0);
    EXPECT_GT(first.energy.friction, 0.0);
    builds_at_checkpoint = first.neighbors.rebuild_count();
    std::printf("[measured] dt %.3e, %zu touching, %zu sheared, %zu rebuilds at the checkpoint\n",
                first.dt, touching, sheared, builds_at_checkpoint);
    EXPECT_GT(builds_at_checkpoint, 2u);
    io::write_checkpoint(ckpt, first, {{"stage", std::int64_t{2}}, {"rng", std::string("s=42")}});
    EXPECT_FALSE(fs::exists(dir.path / "state.h5.tmp"));
  }

  // A fresh process would rebuild the scene from the case; its particle order, forces and
  // neighbour state are all replaced by the checkpoint's.
  core::System resumed = resume_scene();
  const io::AttributeList extras = io::read_checkpoint(ckpt, resumed);
  ASSERT_EQ(extras.size(), 2u);
  EXPECT_EQ(extras[0].first, "stage");
  EXPECT_EQ(std::get<std::int64_t>(extras[0].second), 2);
  EXPECT_EQ(std::get<std::string>(extras[1].second), "s=42");
  EXPECT_EQ(resumed.step, static_cast<std::uint64_t>(n_half));
  for (int k = 0; k < n_half; ++k) resumed.advance();
  EXPECT_GT(resumed.neighbors.rebuild_count(), builds_at_checkpoint);
  expect_same_state(whole, resumed);
}

// A particle that crossed into another cell since the last build: the Morton order of its
// current position differs from the saved order, and a resumed run must still apply a load
// named by id to the right particle (the System's id -> index map is made at rebuilds only).
TEST(Checkpoint, LoadsFollowTheSavedOrderAfterACellCrossing) {
  ScratchDir dir("checkpoint_order");
  const double r = 0.2e-3;
  auto scene = [&] {
    // Periodic x fixes the grid: 6 cells of 0.5 mm (2 R + skin).
    core::System s = make_system({elastic_material(1e5, 5e4)}, 0.1e-3);
    s.domain.lo = {0, -1e-3, -1e-3};
    s.domain.hi = {3e-3, 1e-3, 1e-3};
    s.domain.periodic_x = true;
    s.particles.add(0.99e-3, 0, 0, r, 2650, 0);  // id 0, cell 1
    s.particles.add(0.49e-3, 0, 0, r, 2650, 0);  // id 1, cell 0, 10 um from cell 1
    s.particles.vx[1] = 0.2;
    s.loads.push_back({1, {0, 1e-6, 0}, {0, 0, 0}});
    return s;
  };
  auto run = [](core::System& s, int steps) {
    for (int k = 0; k < steps; ++k) s.advance();
  };
  core::System whole = scene();
  whole.prepare();
  whole.dt = 5e-7;
  run(whole, 450);
  // No rebuild after prepare(): particle 1 moves 45 um < skin / 2.
  ASSERT_EQ(whole.neighbors.rebuild_count(), 1u);

  const fs::path ckpt = dir.path / "state.h5";
  {
    core::System first = scene();
    first.prepare();
    first.dt = 5e-7;
    run(first, 150);
    ASSERT_GT(first.particles.x[index_of(first, 1)], 0.5e-3);  // in cell 1 now
    ASSERT_EQ(first.particles.id[0], 1u);                      // saved order: id 1 first
    io::write_checkpoint(ckpt, first);
  }
  core::System resumed = scene();
  io::read_checkpoint(ckpt, resumed);
  run(resumed, 300);
  expect_same_particles(whole.particles, resumed.particles);
  EXPECT_GT(resumed.particles.vy[index_of(resumed, 1)], 0.0);
  EXPECT_EQ(resumed.particles.vy[index_of(resumed, 0)], 0.0);
}

TEST(Checkpoint, RefusesADifferentCase) {
  ScratchDir dir("checkpoint_mismatch");
  core::System s = resume_scene();
  start(s);
  for (int k = 0; k < 10; ++k) s.advance();
  const fs::path ckpt = dir.path / "state.h5";
  io::write_checkpoint(ckpt, s);
  auto message = [&](core::System& other) {
    try {
      io::read_checkpoint(ckpt, other);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  core::System stiffer = resume_scene();
  stiffer.materials.materials[0].kn *= 1.001;
  EXPECT_NE(message(stiffer).find("material"), std::string::npos) << message(stiffer);
  core::System renamed = resume_scene();
  renamed.walls[1].name = "platen";
  EXPECT_NE(message(renamed).find("'roof'"), std::string::npos) << message(renamed);
  core::System wider = resume_scene();
  wider.domain.hi[0] *= 2;
  EXPECT_NE(message(wider).find("domain"), std::string::npos) << message(wider);
  core::System more = resume_scene();
  more.particles.add(0.001, 0.001, 0.01, 0.5e-3, 2650, 0);
  EXPECT_NE(message(more).find("particles"), std::string::npos) << message(more);
}

TEST(Checkpoint, RefusesADamagedFileAndLeavesTheSystemAlone) {
  ScratchDir dir("checkpoint_damaged");
  core::System s = resume_scene();
  start(s);
  for (int k = 0; k < 10; ++k) s.advance();
  const fs::path ckpt = dir.path / "state.h5";
  io::write_checkpoint(ckpt, s);
  {
    // A pair naming a particle beyond the store would send the kernels out of bounds.
    const hid_t f = H5Fopen(ckpt.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    std::vector<std::uint32_t> i = read_u32(f, "/pairs/i");
    ASSERT_FALSE(i.empty());
    i.back() = 1000000;
    const hid_t d = H5Dopen2(f, "/pairs/i", H5P_DEFAULT);
    EXPECT_GE(H5Dwrite(d, H5T_NATIVE_UINT32, H5S_ALL, H5S_ALL, H5P_DEFAULT, i.data()), 0);
    H5Dclose(d);
    H5Fclose(f);
  }
  core::System other = resume_scene();
  const std::size_t n = other.particles.size();
  const double x0 = other.particles.x[0];
  try {
    io::read_checkpoint(ckpt, other);
    ADD_FAILURE() << "a damaged checkpoint was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("damaged"), std::string::npos) << e.what();
  }
  EXPECT_EQ(other.particles.size(), n);
  EXPECT_EQ(other.particles.x[0], x0);
  EXPECT_EQ(other.step, 0u);
}

}  // namespace
