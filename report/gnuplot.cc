// Running gnuplot on a script; the survey map.
#include "report/gnuplot.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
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

namespace {

// The targets, as gnuplot data blocks: found (x y σ) with labels, and truth.
void MarkerBlocks(const MapOptions& opt, std::ostringstream* s) {
  char row[160];
  *s << "$found << EOD\n";
  for (const MapMarker& m : opt.found) {
    std::snprintf(row, sizeof row, "%.3f %.3f %.4f \"%s\"\n", m.east_m, m.north_m,
                  std::max(m.sigma_m, 0.05), m.label.c_str());
    *s << row;
  }
  *s << "EOD\n$truth << EOD\n";
  for (const MapMarker& m : opt.truth) {
    std::snprintf(row, sizeof row, "%.3f %.3f\n", m.east_m, m.north_m);
    *s << row;
  }
  *s << "EOD\n";
}

}  // namespace

Status PlotMap(const std::vector<double>& east_m, const std::vector<double>& north_m,
               const std::vector<double>& value, const std::string& out_png,
               const MapOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) return Error(why);
  if (east_m.empty() || east_m.size() != north_m.size() || north_m.size() != value.size())
    return Error(out_png + ": nothing to map (no frame with a position)");
  // At equal scales a survey of a few long lines is a thin strip: the narrower
  // axis is widened to at least 60 % of the other, about the data's middle.
  const auto [e0, e1] = std::minmax_element(east_m.begin(), east_m.end());
  const auto [n0, n1] = std::minmax_element(north_m.begin(), north_m.end());
  const double de = *e1 - *e0, dn = *n1 - *n0, span = 0.6 * std::max(de, dn) + 2;
  const double half_e = std::max(de + 2, span) / 2, half_n = std::max(dn + 2, span) / 2;
  const double ce = (*e0 + *e1) / 2, cn = (*n0 + *n1) / 2;
  std::ostringstream s;
  s << "set xrange [" << ce - half_e << ":" << ce + half_e << "]\nset yrange ["
    << cn - half_n << ":" << cn + half_n << "]\n";
  s << "set terminal pngcairo size " << opt.width << "," << opt.height
    << " enhanced font 'DejaVu Sans,11' background rgb 'white'\n"
    << "set output '" << out_png << "'\n"
    << "set title '" << opt.title << "' noenhanced\nset xlabel 'east, m'\n"
    << "set ylabel 'north, m'\nset cblabel '" << opt.value_label << "'\n"
    << "set size ratio -1\nset grid lc rgb '#dddddd'\n"
    << "set palette defined (0 '#440154', 1 '#3b528b', 2 '#21918c', 3 '#5ec962', "
       "4 '#fde725')\n"
    << "set logscale cb\nset format cb '%g'\n"  // a strong target would hide the rest
    << "set key outside below horizontal\n$track << EOD\n";
  char row[96];
  for (size_t k = 0; k < east_m.size(); ++k) {
    std::snprintf(row, sizeof row, "%.3f %.3f %.6g\n", east_m[k], north_m[k],
                  std::max(value[k], 1e-3));  // the log scale has no 0
    s << row;
  }
  s << "EOD\n";
  MarkerBlocks(opt, &s);
  s << "plot $track using 1:2:3 with points pt 7 ps 0.6 lc palette notitle";
  if (!opt.truth.empty())
    s << ", $truth using 1:2 with points pt 2 ps 3 lw 2 lc rgb '#e41a1c' title 'truth'";
  if (!opt.found.empty())
    s << ", $found using 1:2 with points pt 6 ps 2.5 lw 2 lc rgb '#000000' "
         "title 'found', $found using 1:2:3 with circles lw 1 lc rgb '#000000' "
         "fs empty title '1σ', $found using 1:2:4 with labels left offset 1.5,0 "
         "font ',12' notitle";
  s << "\n";
  Result<std::string> r = RunGnuplot(s.str(), opt.gnuplot);
  if (!r) return Error(out_png + ": " + r.error());
  return Status::Ok();
}

}  // namespace tensorcal::report
