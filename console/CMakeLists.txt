# console/: `tensorcal console`, the operator's web page (docs/console.md). Above
# daemon/ (it reads the stream and parses broker URLs as the daemon does), below
# cli/. HTTP: cpp-httplib, the Debian package, through pkg-config.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
find_package(spdlog REQUIRED)

# The page's files, embedded as string constants at configure time: no tool runs
# and nothing is fetched. Editing an asset re-runs the configure step.
set(CONSOLE_ASSETS assets/console.html assets/console.css assets/console.js
  assets/login.html)
foreach(asset IN LISTS CONSOLE_ASSETS)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${asset})
  file(READ ${asset} content)
  string(FIND "${content}" ")tcasset" clash)
  if(NOT clash EQUAL -1)
    message(FATAL_ERROR "${asset}: contains )tcasset, the embedding's delimiter")
  endif()
  get_filename_component(stem ${asset} NAME_WE)
  string(TOUPPER "${stem}" stem)
  get_filename_component(ext ${asset} LAST_EXT)
  string(SUBSTRING "${ext}" 1 -1 ext)
  string(TOUPPER "${ext}" ext)
  if(stem STREQUAL "LOGIN")
    set(LOGIN_HTML "${content}")
  else()
    set(CONSOLE_${ext} "${content}")
  endif()
endforeach()
configure_file(console_assets.cc.in ${CMAKE_CURRENT_BINARY_DIR}/console_assets.cc @ONLY)

add_library(tensorcal_console STATIC console.cc rig_view.cc
  ${CMAKE_CURRENT_BINARY_DIR}/console_assets.cc)
target_include_directories(tensorcal_console PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tensorcal_console PUBLIC tensorcal_locate nlohmann_json::nlohmann_json
  PRIVATE tensorcal_mqtt PkgConfig::HTTPLIB spdlog::spdlog Threads::Threads)
