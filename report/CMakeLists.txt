# report/: the calibration report (self-contained HTML, plots by gnuplot).
add_library(tensorcal_report STATIC report.cc gnuplot.cc)
target_link_libraries(tensorcal_report PUBLIC tensorcal_formats)
target_compile_definitions(tensorcal_report PRIVATE TENSORCAL_VERSION="${PROJECT_VERSION}")
