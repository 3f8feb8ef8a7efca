// The targets file (docs/targets.md): the buried targets a survey found, as a
// GeoJSON FeatureCollection (RFC 7946: Point features at [lon, lat], which QGIS
// and GDAL open) or as CSV with the same columns plus lat and lon.
//
//   std::vector<TargetRecord> found = ...;
//   Status s = WriteTargetsFile("day.targets.geojson", found, TargetsFormat::kGeoJson);
//   auto back = ReadTargetsGeoJson("day.targets.geojson");   // the Python client's too
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "locate/locate.h"

namespace tensorcal::formats {

// One target with where and when it is on the earth.
struct TargetRecord {
  locate::Target target;
  double lat_deg = 0, lon_deg = 0;
  std::string calibration;  // the id of the calibration in force
};

enum class TargetsFormat { kGeoJson, kCsv };

// A target's properties, in order: id, time, depth_m, moment_Am2, sigma_east_m,
// sigma_north_m, sigma_depth_m, snr, dipolarity, calibration, then the added
// members. The one definition the file's features and the stream's TARGET line
// share. Returned as JSON text of one object.
std::string TargetPropertiesJson(const TargetRecord& r);
// Back from such an object (a feature's properties or a TARGET line) with its
// lon and lat; the error names what is missing.
Result<TargetRecord> TargetFromJson(const std::string& properties_json, double lat_deg,
                                    double lon_deg);
// A stream TARGET line (rig::TargetLine) back: its properties, lat and lon.
Result<TargetRecord> TargetFromLine(std::string_view line_json);

// The properties every feature carries, in order (the CSV's columns after lat, lon).
std::string TargetsGeoJson(const std::vector<TargetRecord>& targets);
std::string TargetsCsv(const std::vector<TargetRecord>& targets);
// Written beside the path and renamed over it: readable whole at every instant.
Status WriteTargetsFile(const std::string& path, const std::vector<TargetRecord>& targets,
                        TargetsFormat format);
// A file written by TargetsGeoJson; the error names the file and feature.
Result<std::vector<TargetRecord>> ReadTargetsGeoJson(const std::string& path);

}  // namespace tensorcal::formats
