# packaging/: what a rig's installation holds besides the binaries and systemd/
# (manual pages generated from the programs' own tables, the example configs,
# the docs, the Python client as a wheel) and the Debian package that CPack
# makes of the install() rules, the one list of what is installed
# (scripts/package.sh; docs/packaging.md).
include(GNUInstallDirs)

# Manual pages: written by the programs themselves (tensorcal --man walks its
# CLI11 App; tensorcald --man 5 the key table, --man 8 its App), so an option
# or a key cannot be missing. tests/check_man_pages.sh holds them to that.
set(TENSORCAL_MAN_DIR ${CMAKE_CURRENT_BINARY_DIR}/man CACHE INTERNAL "generated pages")
set(man_pages)
function(tensorcal_man page program)  # ARGN: the program's arguments
  set(out ${TENSORCAL_MAN_DIR}/${page})
  get_filename_component(ext ${page} LAST_EXT)
  string(SUBSTRING ${ext} 1 -1 section)
  add_custom_command(OUTPUT ${out} ${out}.gz
    COMMAND ${CMAKE_COMMAND} -E make_directory ${TENSORCAL_MAN_DIR}
    COMMAND sh -c "out=$1; shift; ASAN_OPTIONS=detect_leaks=0 \"$@\" > \"$out\" && gzip -9n < \"$out\" > \"$out.gz\""
            sh ${out} $<TARGET_FILE:${program}> ${ARGN}
    DEPENDS ${program} VERBATIM)
  install(FILES ${out}.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
  set(man_pages ${man_pages} ${out} PARENT_SCOPE)
endfunction()
tensorcal_man(tensorcal.1 tensorcal --man)
tensorcal_man(tensorcald.8 tensorcald --man 8)
tensorcal_man(tensorcal.toml.5 tensorcald --man 5)
add_custom_target(man ALL DEPENDS ${man_pages})

# The Python client as a wheel: pip installs a wheel from a read-only folder
# (/usr/share is), where a source tree would need to be written to while built.
# Debian's python3 (python3-pip, python3-wheel), whatever else is on the PATH.
set(py_src ${PROJECT_SOURCE_DIR}/clients/python)
file(STRINGS ${py_src}/pyproject.toml py_version REGEX "^version = ")
string(REGEX REPLACE "^version = \"(.*)\"" "\\1" py_version "${py_version}")
set(py_tree ${CMAKE_CURRENT_BINARY_DIR}/python/tree)
set(wheel ${CMAKE_CURRENT_BINARY_DIR}/python/dist/tensorcal-${py_version}-py3-none-any.whl)
file(GLOB_RECURSE py_files CONFIGURE_DEPENDS ${py_src}/src/*.py)
add_custom_command(OUTPUT ${wheel}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${py_tree}
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${py_src}/src ${py_tree}/src
  COMMAND ${CMAKE_COMMAND} -E copy ${py_src}/pyproject.toml ${py_src}/README.md ${py_tree}
  COMMAND /usr/bin/python3 -m pip wheel -q --no-deps --no-build-isolation --no-index
          -w ${CMAKE_CURRENT_BINARY_DIR}/python/dist ${py_tree}
  DEPENDS ${py_files} ${py_src}/pyproject.toml ${py_src}/README.md VERBATIM)
add_custom_target(python_wheel ALL DEPENDS ${wheel})
install(FILES ${wheel} DESTINATION ${CMAKE_INSTALL_DATADIR}/tensorcal/python)
install(FILES ${py_src}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR} RENAME python-client.md)

# The examples (systemd/ installs tensorcal.toml there too) and the docs.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples
  FILES_MATCHING PATTERN "*.toml" PATTERN "tensorcal.toml" EXCLUDE)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}
  FILES_MATCHING PATTERN "*.md" PATTERN "*.png")

# Debian's own files: the copyright notice and the changelog, compressed as
# policy wants them.
configure_file(changelog.in ${CMAKE_CURRENT_BINARY_DIR}/changelog @ONLY)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/changelog.gz
  COMMAND sh -c "gzip -9n < \"$1\" > \"$1.gz\"" sh ${CMAKE_CURRENT_BINARY_DIR}/changelog
  DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/changelog VERBATIM)
add_custom_target(debian_changelog ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/changelog.gz)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/changelog.gz copyright
  DESTINATION ${CMAKE_INSTALL_DOCDIR})

include(${CMAKE_CURRENT_SOURCE_DIR}/Deb.cmake)
