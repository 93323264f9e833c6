# The `treerecon view` page, embedded into treerecon_view at build time (no network, no loose
# files at run time): the page's own files from web/viewer/src and three.js from
# web/viewer/node_modules (`npm ci --prefix web/viewer`, run by scripts/setup-deps.sh).
function(treerecon_embed_viewer target)
  set(web ${PROJECT_SOURCE_DIR}/web/viewer)
  set(three ${web}/node_modules/three)
  set(assets
    "/index.html|${web}/src/index.html"
    "/main.js|${web}/src/main.js"
    "/style.css|${web}/src/style.css")
  if(EXISTS ${three}/build/three.module.min.js)
    list(APPEND assets
      "/three/three.module.min.js|${three}/build/three.module.min.js"
      "/three/addons/controls/OrbitControls.js|${three}/examples/jsm/controls/OrbitControls.js"
      "/three/addons/loaders/GLTFLoader.js|${three}/examples/jsm/loaders/GLTFLoader.js"
      "/three/addons/utils/BufferGeometryUtils.js|${three}/examples/jsm/utils/BufferGeometryUtils.js")
    target_compile_definitions(${target} PUBLIC TREERECON_VIEW_HAS_THREE=1)
  else()
    message(WARNING "treerecon view: ${three} is missing (run scripts/setup-deps.sh or "
                    "`npm ci --prefix web/viewer`); the page will say so instead of drawing")
  endif()
  set(files "")
  foreach(pair IN LISTS assets)
    string(FIND "${pair}" "|" bar)
    math(EXPR from "${bar} + 1")
    string(SUBSTRING "${pair}" ${from} -1 file)
    list(APPEND files ${file})
  endforeach()
  set(out ${CMAKE_CURRENT_BINARY_DIR}/treerecon_view_assets.cpp)
  string(REPLACE ";" "@@" assets_arg "${assets}")
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DOUTPUT=${out} "-DASSETS=${assets_arg}" -P ${PROJECT_SOURCE_DIR}/cmake/embed_assets.cmake
    DEPENDS ${files} ${PROJECT_SOURCE_DIR}/cmake/embed_assets.cmake
    COMMENT "Embedding the treerecon view page"
    VERBATIM)
  target_sources(${target} PRIVATE ${out})
endfunction()
