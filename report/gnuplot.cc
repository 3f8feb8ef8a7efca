// Running gnuplot on a script; the survey map.
#include "report/gnuplot.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

namespace tensorcal::report {

Result<std::string> RunGnuplot(const std::string& script_text,
                               const std::string& gnuplot) {
  char script[] = "/tmp/tensorcal-plot-XXXXXX";
  const int fd = mkstemp(script);
  if (fd < 0)
    return Error(std::string("report: cannot create a temporary file: ") +
                 std::strerror(errno));
  const std::string err = std::string(script) + ".err";
  const bool wrote = write(fd, script_text.data(), script_text.size()) ==
                     static_cast<ssize_t>(script_text.size());
  close(fd);
  if (!wrote) {
    unlink(script);
    return Error("report: cannot write the plot script");
  }
  const std::string cmd = "'" + gnuplot + "' '" + script + "' 2>'" + err + "'";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  if (p) {
    char buf[65536];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  }
  const int status = p ? pclose(p) : -1;
  std::string why;
  {
    std::ifstream e(err);
    std::getline(e, why, '\0');
  }
  unlink(script);
  unlink(err.c_str());
  if (status != 0) {
    if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
      return Error("report: gnuplot not found (" + gnuplot +
                   "); install the gnuplot-nox package");
    }
    return Error("report: gnuplot failed: " + why.substr(0, 400));
  }
  return out;
}

bool MapOptions::IsValid(std::string* error) const {
  if (width < 100 || height < 100 || width > 10000 || height > 10000) {
    *error = "survey map: width and height must be 100..10000 pixels";
    return false;
  }
  return true;
}

Status PlotMap(const std::vector<double>& lon, const std::vector<double>& lat,
               const std::vector<double>& value, const std::string& out_png,
               const MapOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) return Error(why);
  if (lon.empty() || lon.size() != lat.size() || lat.size() != value.size())
    return Error(out_png + ": nothing to map (no frame with a position)");
  std::ostringstream s;
  // Degrees of longitude shrink with latitude: equal metres on both axes
  // (the y unit 1/cos(lat) times the x unit).
  double mean_lat = 0;
  for (double v : lat) mean_lat += v / static_cast<double>(lat.size());
  s << "set terminal pngcairo size " << opt.width << "," << opt.height
    << " enhanced font 'DejaVu Sans,11' background rgb 'white'\n"
    << "set output '" << out_png << "'\n"
    << "set title '" << opt.title << "'\nset xlabel 'longitude, °E'\n"
    << "set ylabel 'latitude, °N'\nset cblabel '" << opt.value_label << "'\n"
    << "set size ratio " << -1 / std::cos(mean_lat * M_PI / 180) << "\n"
    << "set grid lc rgb '#dddddd'\n"
    << "set palette defined (0 '#440154', 1 '#3b528b', 2 '#21918c', 3 '#5ec962', "
       "4 '#fde725')\n"
    << "set format x '%.5f'\nset format y '%.5f'\nset xtics rotate by -40\nunset key\n"
    << "$track << EOD\n";
  char row[96];
  for (size_t k = 0; k < lon.size(); ++k) {
    std::snprintf(row, sizeof row, "%.8f %.8f %.6g\n", lon[k], lat[k], value[k]);
    s << row;
  }
  s << "EOD\nplot $track using 1:2:3 with points pt 7 ps 0.6 lc palette\n";
  Result<std::string> r = RunGnuplot(s.str(), opt.gnuplot);
  if (!r) return Error(out_png + ": " + r.error());
  return Status::Ok();
}

}  // namespace tensorcal::report
