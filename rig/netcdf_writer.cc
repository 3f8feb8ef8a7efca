// NetcdfWriter: frames into columns, columns into a CF trajectory file.
#include "rig/netcdf_writer.h"

#include <netcdf.h>
#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <new>
#include <nlohmann/json.hpp>
#include <span>

namespace tensorcal::rig {

namespace {

constexpr const char* kAxes = "xyz";
constexpr const char* kCoordinates = "time lat lon alt";

// One variable along obs: what it is called and says, and where its buffered
// column lives (read at each write, so a column may be placed after the Var).
struct Var {
  std::string name;
  nc_type type;
  const char* units;          // nullptr: none (flags, ids)
  const char* standard_name;  // nullptr: long_name only
  std::string long_name;
  std::function<const void*()> data;
  int id = -1;
};

Status NcError(const std::string& path, int rc, const std::string& what) {
  return Error(path + ": " + what + ": " + nc_strerror(rc));
}

}  // namespace

uint8_t FrameFlags(const TensorFrame& f) {
  const bool stale = f.position && f.position->stale;
  return static_cast<uint8_t>(
      (f.gap_before ? kFlagGap : 0) | (HasFix(f) ? 0 : kFlagNoFix) |
      (f.temp_out_of_range ? kFlagOutOfRange : 0) | (stale ? kFlagStaleFix : 0));
}

// One block of memory for every column, left uninitialised (each element is
// written before it is read) and backed by huge pages where the kernel offers
// them on request: a write's 4 MB of columns then costs two page faults rather
// than a thousand, and no pass of zeros before the first frame.
class ColumnArena {
 public:
  ColumnArena() = default;
  ColumnArena(const ColumnArena&) = delete;
  ColumnArena& operator=(const ColumnArena&) = delete;
  ~ColumnArena() { std::free(base_); }
  // Room for `bytes`, in one allocation aligned to a huge page.
  void Reserve(size_t bytes) {
    constexpr size_t kHuge = size_t{2} << 20;
    size_ = (bytes + kHuge - 1) / kHuge * kHuge;
    base_ = static_cast<char*>(std::aligned_alloc(kHuge, size_));
    if (base_ == nullptr) throw std::bad_alloc();
    madvise(base_, size_, MADV_HUGEPAGE);  // advice only: without it, small pages
  }
  template <class T>
  std::span<T> Take(size_t count) {
    used_ = (used_ + 63) / 64 * 64;
    T* p = reinterpret_cast<T*>(base_ + used_);
    used_ += count * sizeof(T);
    return {p, count};
  }
  template <class T>
  static size_t Bytes(size_t count) {
    return (count * sizeof(T) + 63) / 64 * 64;
  }

 private:
  char* base_ = nullptr;
  size_t size_ = 0, used_ = 0;
};

// The frames since the last write, one column per variable, each sized for a
// whole write once: a frame is stored by index, not pushed back 37 times.
struct NetcdfWriter::Columns {
  std::span<double> time, lat, lon, tmi;
  std::array<std::span<double>, 3> b;
  std::array<std::span<double>, 12> sensor;  // b1_x … b4_z
  std::span<float> alt, temp, age, heading, roll, pitch;
  std::array<std::span<float>, 9> g;
  std::span<unsigned long long> seq;
  std::span<signed char> fix;
  std::span<unsigned char> flags;
  std::span<char> cal;  // cal_len_ bytes a frame, NUL-padded
  std::vector<Var> vars;
  int cal_id = -1;
  size_t n = 0;  // frames held
  ColumnArena arena;

  void Size(size_t frames, size_t cal_len) {
    std::array<std::span<double>*, 7 + 12> doubles{&time, &lat,  &lon, &tmi,
                                                   &b[0], &b[1], &b[2]};
    std::array<std::span<float>*, 15> floats{&alt, &temp, &age, &heading, &roll, &pitch};
    for (int k = 0; k < 12; ++k) doubles[7 + k] = &sensor[k];
    for (int k = 0; k < 9; ++k) floats[6 + k] = &g[k];
    arena.Reserve(doubles.size() * ColumnArena::Bytes<double>(frames) +
                  floats.size() * ColumnArena::Bytes<float>(frames) +
                  ColumnArena::Bytes<unsigned long long>(frames) +
                  2 * ColumnArena::Bytes<char>(frames) +
                  ColumnArena::Bytes<char>(frames * cal_len));
    for (auto* v : doubles) *v = arena.Take<double>(frames);
    for (auto* v : floats) *v = arena.Take<float>(frames);
    seq = arena.Take<unsigned long long>(frames);
    fix = arena.Take<signed char>(frames);
    flags = arena.Take<unsigned char>(frames);
    cal = arena.Take<char>(frames * cal_len);
  }
  void Add(const TensorFrame& f, size_t cal_len);
  void DescribeVars();
};

void NetcdfWriter::Columns::Add(const TensorFrame& f, size_t cal_len) {
  const size_t i = n++;
  time[i] = static_cast<double>(f.utc_ns / 1'000'000'000) +
            static_cast<double>(f.utc_ns % 1'000'000'000) * 1e-9;
  seq[i] = f.seq;
  const FramePosition* p = f.position ? &*f.position : nullptr;
  const bool horizontal = HasFix(f);
  lat[i] = horizontal ? p->lat_deg : NC_FILL_DOUBLE;
  lon[i] = horizontal ? p->lon_deg : NC_FILL_DOUBLE;
  alt[i] = horizontal && std::isfinite(p->alt_m) ? static_cast<float>(p->alt_m)
                                                 : NC_FILL_FLOAT;
  age[i] = p && std::isfinite(p->age_s) ? static_cast<float>(p->age_s) : NC_FILL_FLOAT;
  fix[i] = static_cast<signed char>(p ? p->fix : 0);
  const bool headed = horizontal && std::isfinite(p->heading_deg);
  heading[i] = headed ? static_cast<float>(p->heading_deg) : NC_FILL_FLOAT;
  roll[i] = headed ? static_cast<float>(p->roll_deg) : NC_FILL_FLOAT;
  pitch[i] = headed ? static_cast<float>(p->pitch_deg) : NC_FILL_FLOAT;
  for (int a = 0; a < 3; ++a) b[a][i] = f.tensor.centre[a];
  for (int s = 0; s < 4; ++s)
    for (int a = 0; a < 3; ++a) sensor[3 * s + a][i] = f.b[s][a];
  tmi[i] = f.tensor.tmi;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) g[3 * r + c][i] = static_cast<float>(f.tensor.g(r, c));
  temp[i] = f.temp_C ? static_cast<float>(*f.temp_C) : NC_FILL_FLOAT;
  flags[i] = FrameFlags(f);
  char* id = cal.data() + i * cal_len;
  const std::string& text = f.calibration.str();
  const size_t used = std::min(cal_len, text.size());
  std::memcpy(id, text.data(), used);
  std::memset(id + used, 0, cal_len - used);
}

void NetcdfWriter::Columns::DescribeVars() {
  auto add = [this](std::string name, nc_type t, const char* units, const char* std_name,
                    std::string long_name, auto* column) {
    vars.push_back({std::move(name), t, units, std_name, std::move(long_name),
                    [column] { return static_cast<const void*>(column->data()); }});
  };
  add("time", NC_DOUBLE, "seconds since 1970-01-01 00:00:00 UTC", "time",
      "time of the frame (the last averaged ADC frame), UTC", &time);
  add("seq", NC_UINT64, nullptr, nullptr, "output frame number (the TENSOR line's seq)",
      &seq);
  add("lat", NC_DOUBLE, "degrees_north", "latitude", "latitude (WGS 84) of the rig",
      &lat);
  add("lon", NC_DOUBLE, "degrees_east", "longitude", "longitude (WGS 84) of the rig",
      &lon);
  add("alt", NC_FLOAT, "m", "altitude", "height of the rig above mean sea level", &alt);
  for (int a = 0; a < 3; ++a)
    add(std::string("b_") + kAxes[a], NC_DOUBLE, "nT", nullptr,
        std::string("centre magnetic field, ") + kAxes[a] + " (platform frame)", &b[a]);
  add("tmi", NC_DOUBLE, "nT", nullptr,
      "total magnetic intensity (norm of the centre field)", &tmi);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      add(std::string("B") + kAxes[i] + kAxes[j], NC_FLOAT, "nT m-1", nullptr,
          std::string("magnetic gradient tensor dB") + kAxes[i] + "/d" + kAxes[j],
          &g[3 * i + j]);
  add("temperature", NC_FLOAT, "degree_Celsius", nullptr,
      "mean temperature of the sensor heads", &temp);
  add("gnss_age", NC_FLOAT, "s", nullptr,
      "frame time minus the time of the GNSS fix used", &age);
  add("fix", NC_BYTE, nullptr, nullptr, "GNSS fix mode (0 none, 2 2-D, 3 3-D)", &fix);
  add("flags", NC_UBYTE, nullptr, nullptr, "frame quality flags", &flags);
  // Added for target location (docs/targets.md): the attitude and each sensor's
  // calibrated vector, at its own position on the cross.
  add("heading_deg", NC_FLOAT, "degree", "platform_yaw",
      "azimuth of the platform x axis from true north, clockwise (source: GNSS course "
      "over ground plus [gnss] heading_offset_deg)",
      &heading);
  add("roll_deg", NC_FLOAT, "degree", "platform_roll",
      "roll of the platform (level rig: 0)", &roll);
  add("pitch_deg", NC_FLOAT, "degree", "platform_pitch",
      "pitch of the platform (level rig: 0)", &pitch);
  for (int n = 0; n < 4; ++n)
    for (int a = 0; a < 3; ++a)
      add("b" + std::to_string(n + 1) + "_" + kAxes[a], NC_DOUBLE, "nT", nullptr,
          "magnetic field at sensor " + std::to_string(n + 1) + ", " + kAxes[a] +
              " (platform frame; calibrated when a calibration is in force)",
          &sensor[3 * n + a]);
}

bool NetcdfOptions::IsValid(std::string* error) const {
  if (chunk_frames == 0 || chunk_frames > (1u << 24)) {
    *error = "netcdf: chunk_frames must be 1..16777216";
    return false;
  }
  if (trajectory.empty()) {
    *error = "netcdf: trajectory (the trajectory's id) must not be empty";
    return false;
  }
  return true;
}

NetcdfWriter::NetcdfWriter(std::string path, NetcdfOptions o, int ncid)
    : path_(std::move(path)), o_(std::move(o)), ncid_(ncid), cols_(new Columns) {
  cal_len_ = std::max<size_t>(1, o_.calibration_id.size());
  cols_->Size(o_.chunk_frames, cal_len_);
  if (!o_.height_m) {  // the rig's own, so every writer of a rig's file has it
    const nlohmann::json rig = nlohmann::json::parse(o_.rig_json, nullptr, false);
    if (rig.is_object() && rig.contains("height_m") && rig["height_m"].is_number())
      o_.height_m = rig["height_m"].get<double>();
  }
}

NetcdfWriter::~NetcdfWriter() {
  if (ncid_ >= 0) nc_close(ncid_);
}

Result<std::unique_ptr<NetcdfWriter>> NetcdfWriter::Create(const std::string& path,
                                                           NetcdfOptions o) {
  std::string why;
  if (!o.IsValid(&why)) return Error(path + ": " + why);
  int ncid = -1;
  if (int rc = nc_create(path.c_str(), NC_NETCDF4 | NC_CLOBBER, &ncid); rc != NC_NOERR)
    return Error(NcError(path, rc, "cannot create").error());
  std::unique_ptr<NetcdfWriter> w(new NetcdfWriter(path, std::move(o), ncid));
  if (Status s = w->Define(); !s) return Error(s.error());
  return w;
}

Status NetcdfWriter::Check(int rc, const char* what) const {
  if (rc == NC_NOERR) return Status::Ok();
  return NcError(path_, rc, what);
}

namespace {

Status PutText(int ncid, int var, const char* name, const std::string& value) {
  const int rc = nc_put_att_text(ncid, var, name, value.size(), value.data());
  if (rc != NC_NOERR)
    return Error(std::string("attribute ") + name + ": " + nc_strerror(rc));
  return Status::Ok();
}

template <typename T>
int PutFill(int ncid, const Var& v, T fill) {
  return nc_put_att(ncid, v.id, _FillValue, v.type, 1, &fill);
}

// _FillValue of the variable's type: the netCDF defaults, which every tool knows.
// An attribute only, for readers: HDF5 itself never fills (WriteDirect).
int DefineFill(int ncid, const Var& v) {
  switch (v.type) {
    case NC_DOUBLE:
      return PutFill<double>(ncid, v, NC_FILL_DOUBLE);
    case NC_FLOAT:
      return PutFill<float>(ncid, v, NC_FILL_FLOAT);
    case NC_BYTE:
      return PutFill<signed char>(ncid, v, NC_FILL_BYTE);
    case NC_UBYTE:
      return PutFill<unsigned char>(ncid, v, NC_FILL_UBYTE);
    case NC_UINT64:
      return PutFill<unsigned long long>(ncid, v, NC_FILL_UINT64);
    default:
      return NC_NOERR;
  }
}

// Chunks go from the column straight to the file: HDF5 neither fills a chunk in
// memory first (every element up to the file's length is written; the _FillValue
// attribute, set after this, is for readers) nor holds a chunk of every variable
// in its cache until the file closes. The fill and the first touch of the
// cache's memory were half of a replay's time, and the cache most of its memory.
int WriteDirect(int ncid, int var) {
  if (int rc = nc_def_var_fill(ncid, var, NC_NOFILL, nullptr); rc != NC_NOERR) return rc;
  // One byte, less than any chunk (libnetcdf reads 0 as "the file's default").
  return nc_set_var_chunk_cache(ncid, var, 1, 1, 0.75f);
}

Status DescribeVar(int ncid, const Var& v) {
  Status s = PutText(ncid, v.id, "long_name", v.long_name);
  if (s && v.units) s = PutText(ncid, v.id, "units", v.units);
  if (s && v.standard_name) s = PutText(ncid, v.id, "standard_name", v.standard_name);
  if (s && v.name != "time" && v.name != "lat" && v.name != "lon" && v.name != "alt")
    s = PutText(ncid, v.id, "coordinates", kCoordinates);
  if (!s) return Error(v.name + ": " + s.error());
  return Status::Ok();
}

// The attributes CF gives coordinates and flags beyond units and names.
Status DescribeSpecial(int ncid, const Var& v) {
  Status s;
  if (v.name == "time") {
    s = PutText(ncid, v.id, "calendar", "standard");
    if (s) s = PutText(ncid, v.id, "axis", "T");
  } else if (v.name == "lat" || v.name == "lon") {
    s = PutText(ncid, v.id, "axis", v.name == "lat" ? "Y" : "X");
  } else if (v.name == "alt") {
    s = PutText(ncid, v.id, "axis", "Z");
    if (s) s = PutText(ncid, v.id, "positive", "up");
  } else if (v.name == "fix") {
    const signed char values[] = {0, 2, 3};
    if (int rc = nc_put_att_schar(ncid, v.id, "flag_values", NC_BYTE, 3, values); rc)
      return Error("fix: flag_values: " + std::string(nc_strerror(rc)));
    s = PutText(ncid, v.id, "flag_meanings", "no_fix fix_2d fix_3d");
  } else if (v.name == "flags") {
    const unsigned char masks[] = {kFlagGap, kFlagNoFix, kFlagOutOfRange, kFlagStaleFix};
    if (int rc = nc_put_att_uchar(ncid, v.id, "flag_masks", NC_UBYTE, 4, masks); rc)
      return Error("flags: flag_masks: " + std::string(nc_strerror(rc)));
    s = PutText(ncid, v.id, "flag_meanings",
                "gap no_fix out_of_calibrated_range stale_fix");
  }
  if (!s) return Error(v.name + ": " + s.error());
  return Status::Ok();
}

}  // namespace

Status NetcdfWriter::Define() {
  int obs = -1, cal_dim = -1, traj_dim = -1;
  if (Status s = Check(nc_def_dim(ncid_, "obs", NC_UNLIMITED, &obs), "obs"); !s) return s;
  if (Status s =
          Check(nc_def_dim(ncid_, "calibration_strlen", cal_len_, &cal_dim), "dim");
      !s)
    return s;
  if (Status s = Check(
          nc_def_dim(ncid_, "trajectory_strlen", o_.trajectory.size(), &traj_dim), "dim");
      !s)
    return s;
  cols_->DescribeVars();
  const size_t chunk = o_.chunk_frames;
  for (Var& v : cols_->vars) {
    if (Status s =
            Check(nc_def_var(ncid_, v.name.c_str(), v.type, 1, &obs, &v.id), "var");
        !s)
      return s;
    if (Status s =
            Check(nc_def_var_chunking(ncid_, v.id, NC_CHUNKED, &chunk), "chunking");
        !s)
      return s;
    if (Status s = Check(WriteDirect(ncid_, v.id), "no fill"); !s) return s;
    if (Status s = Check(DefineFill(ncid_, v), "fill value"); !s) return s;
    if (Status s = DescribeVar(ncid_, v); !s) return Error(path_ + ": " + s.error());
    if (Status s = DescribeSpecial(ncid_, v); !s) return Error(path_ + ": " + s.error());
    size_t size = 0;
    if (Status s = Check(nc_inq_type(ncid_, v.type, nullptr, &size), "type"); !s)
      return s;
    bytes_per_frame_ += size;
  }
  return DefineStrings(obs, cal_dim, traj_dim);
}

// The per-frame calibration id, the trajectory's id, and the global attributes.
Status NetcdfWriter::DefineStrings(int obs, int cal_dim, int traj_dim) {
  const int cal_dims[] = {obs, cal_dim};
  int& cal = cols_->cal_id;
  if (Status s =
          Check(nc_def_var(ncid_, "calibration", NC_CHAR, 2, cal_dims, &cal), "var");
      !s)
    return s;
  const size_t chunks[] = {o_.chunk_frames, cal_len_};
  if (Status s = Check(nc_def_var_chunking(ncid_, cal, NC_CHUNKED, chunks), "chunking");
      !s)
    return s;
  if (Status s = Check(WriteDirect(ncid_, cal), "no fill"); !s) return s;
  bytes_per_frame_ += cal_len_;
  int traj = -1;
  if (Status s =
          Check(nc_def_var(ncid_, "trajectory", NC_CHAR, 1, &traj_dim, &traj), "var");
      !s)
    return s;
  Status s = PutText(ncid_, cal, "long_name", "id of the calibration in force");
  if (s) s = PutText(ncid_, cal, "_Encoding", "utf-8");
  if (s) s = PutText(ncid_, traj, "cf_role", "trajectory_id");
  if (s) s = PutText(ncid_, traj, "long_name", "survey trajectory");
  if (s) s = PutText(ncid_, NC_GLOBAL, "Conventions", "CF-1.8");
  if (s) s = PutText(ncid_, NC_GLOBAL, "featureType", "trajectory");
  if (s) s = PutText(ncid_, NC_GLOBAL, "title", "magnetic gradient tensor survey");
  if (s) s = PutText(ncid_, NC_GLOBAL, "source", o_.source);
  if (s) s = PutText(ncid_, NC_GLOBAL, "calibration", o_.calibration_json);
  if (s) s = PutText(ncid_, NC_GLOBAL, "calibration_id", o_.calibration_id);
  if (s) s = PutText(ncid_, NC_GLOBAL, "rig", o_.rig_json);
  if (s && !o_.config.empty()) s = PutText(ncid_, NC_GLOBAL, "config", o_.config);
  if (!s) return Error(path_ + ": " + s.error());
  int height = -1;
  if (o_.height_m) {  // a scalar: the sensors' height above the ground surface
    if (Status e = Check(nc_def_var(ncid_, "height_m", NC_DOUBLE, 0, nullptr, &height),
                         "var height_m");
        !e)
      return e;
    s = PutText(ncid_, height, "units", "m");
    if (s)
      s = PutText(ncid_, height, "long_name",
                  "height of the sensors above the ground surface ([geometry] height_m)");
    if (!s) return Error(path_ + ": height_m: " + s.error());
  }
  if (Status e = Check(nc_enddef(ncid_), "enddef"); !e) return e;
  if (o_.height_m) {
    if (Status e = Check(nc_put_var_double(ncid_, height, &*o_.height_m), "height_m"); !e)
      return e;
  }
  return Check(nc_put_var_text(ncid_, traj, o_.trajectory.c_str()), "trajectory");
}

size_t NetcdfWriter::buffered() const { return cols_->n; }

Status NetcdfWriter::Append(std::span<const TensorFrame> frames) {
  if (ncid_ < 0) return Error(path_ + ": the file is closed");
  for (const TensorFrame& f : frames) {
    cols_->Add(f, cal_len_);
    if (buffered() >= o_.chunk_frames) {
      if (Status s = WriteBuffered(); !s) return s;
    }
  }
  return Status::Ok();
}

Status NetcdfWriter::WriteBuffered() {
  const size_t n = buffered();
  if (n == 0) return Status::Ok();
  const size_t start = written_;
  for (const Var& v : cols_->vars) {
    if (Status s = Check(nc_put_vara(ncid_, v.id, &start, &n, v.data()), "write"); !s)
      return Error(s.error() + " (" + v.name + ")");
  }
  const size_t starts[] = {start, 0}, counts[] = {n, cal_len_};
  if (Status s =
          Check(nc_put_vara_text(ncid_, cols_->cal_id, starts, counts, cols_->cal.data()),
                "write calibration");
      !s)
    return s;
  written_ += n;
  cols_->n = 0;
  return Status::Ok();
}

Status NetcdfWriter::Flush() {
  if (ncid_ < 0) return Status::Ok();
  if (Status s = WriteBuffered(); !s) return s;
  return Check(nc_sync(ncid_), "sync");
}

Status NetcdfWriter::Close() {
  if (ncid_ < 0) return Status::Ok();
  Status s = WriteBuffered();
  const int rc = nc_close(ncid_);
  ncid_ = -1;
  if (!s) return s;
  return Check(rc, "close");
}

}  // namespace tensorcal::rig
