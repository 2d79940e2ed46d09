# Installs three.js (the version pinned in package-lock.json) into DEST/node_modules with
# `npm ci`. Run by the build (cmake -DNPM=... -DSRC=... -DDEST=... -P install_three.cmake).
# A failure (no network, registry down) is a warning, not a build error: the report then
# says that its 3D viewer is unavailable. The stamp records the outcome; delete it (or touch
# package-lock.json) to try again.
file(MAKE_DIRECTORY "${DEST}")
configure_file("${SRC}/package.json" "${DEST}/package.json" COPYONLY)
configure_file("${SRC}/package-lock.json" "${DEST}/package-lock.json" COPYONLY)
execute_process(
  COMMAND "${NPM}" ci --no-audit --no-fund --ignore-scripts --loglevel=error
          --fetch-retries=1 --fetch-timeout=60000 --prefix "${DEST}"
  WORKING_DIRECTORY "${DEST}"
  RESULT_VARIABLE rc
  OUTPUT_VARIABLE out
  ERROR_VARIABLE err
  TIMEOUT 300)
if(rc EQUAL 0 AND EXISTS "${DEST}/node_modules/three/build/three.min.js")
  file(WRITE "${DEST}/install.stamp" "ok\n")
else()
  message(WARNING "npm ci for three.js failed (${rc}): ${err}\n"
                  "The build goes on; `lcollision report` will have no 3D viewer.")
  file(WRITE "${DEST}/install.stamp" "failed: ${rc}\n")
endif()
