// Scenes: embedded defaults, TOML files, -p overrides, validation messages (host/scene/scene.h).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "host/util/error.h"
#include "host/scene/scene.h"

namespace fs = std::filesystem;
using ercube::Method;
using ercube::Scene;

namespace {

// Expects loadScene to throw ercube::Error with a one-line message containing every part.
void expectSceneError(const fs::path& file, const std::vector<std::string>& overrides,
                      std::initializer_list<std::string> parts) {
  try {
    ercube::loadScene(file, overrides);
    ADD_FAILURE() << "expected ercube::Error";
  } catch (const ercube::Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
  }
}

class SceneFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    dir = fs::temp_directory_path() / ("ercube_test_scene_" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(dir);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir / name;
    std::ofstream(p) << text;
    return p;
  }
  fs::path dir;
};

}  // namespace

TEST(Scene, DefaultsLoad) {
  const Scene s = ercube::loadScene({}, {});
  EXPECT_EQ(s.source, "<default>");
  EXPECT_EQ(s.volume.generator, "checker");
  EXPECT_EQ(s.volume.size, glm::ivec3(256, 256, 256));
  EXPECT_EQ(s.volume.cube, 5);
  EXPECT_EQ(s.camera.eye, glm::dvec3(128, 128, -64));  // Fig. 6, left column
  EXPECT_EQ(s.camera.look_at, glm::dvec3(128, 128, 128));
  EXPECT_EQ(s.camera.up, glm::dvec3(0, 1, 0));
  EXPECT_DOUBLE_EQ(s.camera.fov_deg, 127);
  EXPECT_EQ(s.camera.image, glm::ivec2(256, 256));
  EXPECT_EQ(s.render.method, Method::ErImage);
  EXPECT_DOUBLE_EQ(s.render.base_rate, 1);
  EXPECT_DOUBLE_EQ(s.render.early_termination, 0);
  ASSERT_EQ(s.transfer.size(), 6u);
  EXPECT_DOUBLE_EQ(s.transfer[2].density, 0.40);
  EXPECT_DOUBLE_EQ(s.transfer[2].rgba.a, 0.85);
  EXPECT_DOUBLE_EQ(s.light.shininess, 24);
  EXPECT_EQ(s.datapath.voxel_bits, 8);
  EXPECT_EQ(s.datapath.weight_bits, 8);
  EXPECT_EQ(s.datapath.color_bits, 8);
  EXPECT_EQ(s.datapath.alpha_bits, 12);
  EXPECT_EQ(s.datapath.buffer_bits, 16);
  EXPECT_EQ(s.datapath.normal_bits, 5);
  EXPECT_EQ(s.reference.supersample, 2);
  EXPECT_DOUBLE_EQ(s.reference.step, 0.25);
  // The defaults agree with the struct initialisers of numerics.h.
  const ercube::num::Datapath d;
  EXPECT_EQ(s.datapath.weight_bits, d.weight_bits);
  EXPECT_EQ(s.datapath.buffer_bits, d.buffer_bits);
  EXPECT_EQ(s.datapath.normal_bits, d.normal_bits);
}

TEST(Scene, Overrides) {
  const Scene s = ercube::loadScene(
      {}, {"camera.eye=[1,2,-3]", "render.method=over", "datapath.color_bits=6", "volume.size=[16, 24, 32]",
           "camera.fov_deg=45", "render.method=under", "light.direction=[0,0,-1]", "arch.pes=4"});
  EXPECT_EQ(s.camera.eye, glm::dvec3(1, 2, -3));
  EXPECT_EQ(s.render.method, Method::Under);  // later overrides win
  EXPECT_EQ(s.datapath.color_bits, 6);
  EXPECT_EQ(s.datapath.alpha_bits, 12);  // siblings untouched
  EXPECT_EQ(s.volume.size, glm::ivec3(16, 24, 32));
  EXPECT_DOUBLE_EQ(s.camera.fov_deg, 45);
  EXPECT_EQ(s.light.direction, glm::dvec3(0, 0, -1));
  // Spaces around the key (a shell quoting slip) are not part of it.
  EXPECT_DOUBLE_EQ(ercube::loadScene({}, {" camera.fov_deg =30"}).camera.fov_deg, 30);
  EXPECT_THROW(ercube::loadScene({}, {"  =30"}), ercube::Error);
  // [arch] is passed through unchecked for the array model.
  ASSERT_NE(s.arch.get("pes"), nullptr);
  EXPECT_EQ(s.arch.get("pes")->value<int64_t>().value_or(-1), 4);
  // A bare word is a string; quoted TOML works too.
  EXPECT_EQ(ercube::loadScene({}, {"render.method=over"}).render.method, Method::Over);
  EXPECT_EQ(ercube::loadScene({}, {"render.method=\"er-f2b\""}).render.method, Method::ErFrontToBack);
  // The resolved table holds the overrides.
  EXPECT_EQ(s.resolved.at_path("datapath.color_bits").value<int64_t>().value_or(0), 6);
}

TEST(Scene, MethodNames) {
  for (Method m : {Method::Under, Method::Over, Method::Er, Method::ErFrontToBack})
    EXPECT_EQ(ercube::parseMethod(ercube::methodName(m), "x"), m);
  EXPECT_EQ(ercube::methodName(Method::ErFrontToBack), "er-f2b");
  EXPECT_EQ(ercube::methodName(Method::Under), "under");
  try {
    ercube::parseMethod("ER", "scene.toml: render.method");
    ADD_FAILURE() << "expected ercube::Error";
  } catch (const ercube::Error& e) {
    const std::string msg = e.what();
    for (const char* p : {"scene.toml: render.method", "under", "over", "er-f2b", "\"ER\""})
      EXPECT_NE(msg.find(p), std::string::npos) << p << " not in " << msg;
  }
  expectSceneError({}, {"render.method=fast"}, {"render.method", "fast", "under, over, er, er-f2b"});
}

TEST(Scene, UnknownKeysNameTheKeyAndListKnownOnes) {
  expectSceneError({}, {"camera.fvo_deg=90"}, {"camera.fvo_deg", "unknown key", "eye", "look_at", "fov_deg", "image"});
  expectSceneError({}, {"bogus.x=1"}, {"bogus", "unknown key", "camera", "datapath", "volume"});
  expectSceneError({}, {"datapath.colour_bits=6"}, {"datapath.colour_bits", "color_bits", "weight_bits"});
  // A value where a table is expected and vice versa.
  expectSceneError({}, {"camera=3"}, {"camera", "expected a table"});
  expectSceneError({}, {"camera.eye.x=3"}, {"camera.eye", "got a table"});
  // Malformed -p.
  expectSceneError({}, {"camera.eye"}, {"camera.eye", "key=value"});
  expectSceneError({}, {"camera..eye=1"}, {"camera..eye", "empty key"});
}

TEST(Scene, WrongTypesAndRangesNameTheKey) {
  expectSceneError({}, {"camera.fov_deg=200"}, {"camera.fov_deg", "200"});
  expectSceneError({}, {"camera.fov_deg=0"}, {"camera.fov_deg"});
  expectSceneError({}, {"camera.fov_deg=abc"}, {"camera.fov_deg", "expected a number", "abc"});
  expectSceneError({}, {"volume.size=[1,2]"}, {"volume.size", "3"});
  expectSceneError({}, {"volume.size=[1,2,3]"}, {"volume.size", "[2, 4096]"});
  expectSceneError({}, {"volume.size=[16.5,16,16]"}, {"volume.size"});
  expectSceneError({}, {"camera.image=[0,64]"}, {"camera.image"});
  expectSceneError({}, {"camera.eye=[1,2]"}, {"camera.eye", "3 numbers"});
  expectSceneError({}, {"camera.eye=[1,\"a\",2]"}, {"camera.eye", "numbers"});
  expectSceneError({}, {"datapath.weight_bits=0"}, {"datapath.weight_bits", "[1, 15]"});
  expectSceneError({}, {"datapath.weight_bits=8.5"}, {"datapath.weight_bits", "integer"});
  expectSceneError({}, {"datapath.buffer_bits=8", "datapath.color_bits=10"}, {"datapath.buffer_bits", "color_bits"});
  expectSceneError({}, {"render.base_rate=0"}, {"render.base_rate"});
  expectSceneError({}, {"render.early_termination=1.5"}, {"render.early_termination"});
  expectSceneError({}, {"light.direction=[0,0,0]"}, {"light.direction", "non-zero"});
  expectSceneError({}, {"transfer.points=[[0,0,0,0,0]]"}, {"transfer.points", "at least two"});
  expectSceneError({}, {"transfer.points=[[0,0,0,0,0],[1,2,0,0,0]]"}, {"transfer.points", "[0, 1]"});
  expectSceneError({}, {"transfer.points=[[0.5,0,0,0,0],[0.2,0,0,0,0]]"}, {"transfer.points", "increasing"});
  expectSceneError({}, {"transfer.points=[[0,0,0,0],[1,0,0,0,0]]"}, {"transfer.points", "[density, r, g, b, a]"});
  expectSceneError({}, {"volume.generator=\"\""}, {"volume"});
}

TEST_F(SceneFiles, FileLayerBetweenDefaultsAndOverrides) {
  const fs::path f =
      write("a.toml", "[camera]\neye = [10.0, 20.0, -30.0]\nfov_deg = 60.0\n[render]\nmethod = \"over\"\n");
  const Scene s = ercube::loadScene(f, {"camera.fov_deg=30"});
  EXPECT_EQ(s.source, f.string());
  EXPECT_EQ(s.camera.eye, glm::dvec3(10, 20, -30));
  EXPECT_DOUBLE_EQ(s.camera.fov_deg, 30);
  EXPECT_EQ(s.render.method, Method::Over);
  EXPECT_EQ(s.volume.generator, "checker");  // defaults fill the rest
  // Errors in a file name the file and the key.
  const fs::path bad = write("bad.toml", "[camera]\nfov_deg = 200.0\n");
  expectSceneError(bad, {}, {bad.string(), "camera.fov_deg"});
  const fs::path unknown = write("unknown.toml", "[render]\nmethd = \"er\"\n");
  expectSceneError(unknown, {}, {unknown.string(), "render.methd", "method"});
}

TEST_F(SceneFiles, SyntaxErrorGivesFileAndLine) {
  const fs::path f = write("syntax.toml", "[camera]\neye = [1.0, 2.0, -3.0]\nfov_deg = = 90\n");
  expectSceneError(f, {}, {f.string() + ":3:"});
  const fs::path g = write("syntax2.toml", "# comment\n\n[render\nmethod = \"er\"\n");
  expectSceneError(g, {}, {g.string() + ":3:"});
  expectSceneError(dir / "missing.toml", {}, {"missing.toml", "cannot open"});
}

TEST_F(SceneFiles, ResolvedSceneRoundTrips) {
  const Scene s = ercube::loadScene({}, {"camera.eye=[1.5,2,-3]", "render.method=er-f2b", "datapath.weight_bits=5",
                                         "volume.generator=sphere", "volume.size=[8,8,8]", "arch.pes=4"});
  const fs::path f = write("resolved.toml", ercube::toToml(s));
  const Scene t = ercube::loadScene(f, {});
  EXPECT_EQ(t.camera.eye, s.camera.eye);
  EXPECT_EQ(t.render.method, Method::ErFrontToBack);
  EXPECT_EQ(t.datapath.weight_bits, 5);
  EXPECT_EQ(t.volume.generator, "sphere");
  EXPECT_EQ(t.volume.size, glm::ivec3(8, 8, 8));
  EXPECT_EQ(t.transfer.size(), s.transfer.size());
  EXPECT_EQ(t.arch.get("pes")->value<int64_t>().value_or(-1), 4);
  EXPECT_EQ(ercube::toToml(t).substr(ercube::toToml(t).find('\n')),
            ercube::toToml(s).substr(ercube::toToml(s).find('\n')));
}

TEST_F(SceneFiles, RelativeVolumeFileIsRelativeToTheScene) {
  fs::create_directories(dir / "sub");
  std::ofstream(dir / "sub" / "v.raw") << std::string(8, '\0');
  const fs::path f = write("sub/scene.toml", "[volume]\nfile = \"v.raw\"\nsize = [2, 2, 2]\n");
  const Scene s = ercube::loadScene(f, {});
  EXPECT_EQ(s.volume.file, dir / "sub" / "v.raw");
  EXPECT_TRUE(s.volume.generator.empty());
}

TEST(Scene, DidYouMeanPicksTheClosestKey) {
  const std::vector<std::string> camera = {"eye", "look_at", "up", "fov_deg", "image"};
  EXPECT_EQ(ercube::didYouMean("fvo_deg", camera, "camera."), "; did you mean camera.fov_deg?");  // a swap is one edit
  EXPECT_EQ(ercube::didYouMean("lookat", camera), "; did you mean look_at?");
  EXPECT_EQ(ercube::didYouMean("imgae", camera), "; did you mean image?");
  EXPECT_EQ(ercube::didYouMean("zoom", camera), "");  // nothing within a third of the length
  EXPECT_EQ(ercube::didYouMean("x", {"y"}), "; did you mean y?");
  EXPECT_EQ(ercube::didYouMean("anything", {}), "");
  expectSceneError({}, {"camera.fvo_deg=90"}, {"camera.fvo_deg: unknown key; did you mean camera.fov_deg?"});
  expectSceneError({}, {"volum.size=[8,8,8]"}, {"volum: unknown key; did you mean volume?"});
  expectSceneError({}, {"arch.memroy_latency=3"},
                   {"arch.memroy_latency: unknown key; did you mean arch.memory_latency?"});
  expectSceneError({}, {"arch.shade.throughptu=2"},
                   {"arch.shade.throughptu: unknown key; did you mean arch.shade.throughput?"});
}

TEST(Scene, ArchIsCheckedOnLoad) {
  expectSceneError({}, {"arch.pes=0"}, {"arch.pes: expected an integer in [1, 1024], got 0"});
  expectSceneError({}, {"arch.pes=1025"}, {"arch.pes", "got 1025"});
  expectSceneError({}, {"arch.fifo_depth=1"}, {"arch.fifo_depth: expected an integer in [2, 4096]"});
  expectSceneError({}, {"arch.interp=3"}, {"arch.interp: expected a table with latency and throughput"});
  EXPECT_NO_THROW(ercube::loadScene({}, {"arch.pes=1024", "arch.interp.latency=5"}));
}

TEST(Scene, NonFiniteNumbersAreRefused) {
  for (const char* o : {"camera.eye=[nan,0,-64]", "camera.look_at=[0,inf,0]", "camera.up=[0,-inf,0]",
                        "light.direction=[nan,nan,nan]", "camera.eye=[1e7,0,-64]"})
    expectSceneError({}, {o}, {std::string(o).substr(0, std::string(o).find('=')), "expected finite numbers"});
  for (const char* o : {"camera.fov_deg=nan", "camera.fov_deg=inf", "light.ambient=nan", "render.base_rate=inf",
                        "reference.step=nan", "render.early_termination=nan"})
    expectSceneError({}, {o}, {std::string(o).substr(0, std::string(o).find('='))});
  expectSceneError({}, {"transfer.points=[[0,0,0,0,0],[1,1,1,1,nan]]"}, {"transfer.points", "[0, 1]"});
  expectSceneError({}, {"volume.size=[nan,8,8]"}, {"volume.size"});
  expectSceneError({}, {"camera.image=[inf,64]"}, {"camera.image"});
}

TEST(Scene, CameraNeedsAViewDirectionAndAnUp) {
  expectSceneError({}, {"camera.look_at=[128,128,-64]"}, {"camera.look_at: expected a point other than camera.eye"});
  expectSceneError({}, {"camera.up=[0,0,1]"}, {"camera.up: expected a vector not parallel to the view direction"});
  expectSceneError({}, {"camera.up=[0,0,0]"}, {"camera.up"});
  expectSceneError({}, {"camera.up=[1,1,1]", "camera.look_at=[192,192,0]"}, {"camera.up"});  // view (64,64,64)
  EXPECT_NO_THROW(ercube::loadScene({}, {"camera.up=[0,1,1e-3]"}));
  for (const char* fov : {"0", "-1", "179.5", "180", "360"})
    expectSceneError({}, {std::string("camera.fov_deg=") + fov}, {"camera.fov_deg: expected a number in (0, 179]"});
}

TEST(Scene, SizesOverTheMemoryLimitsAreRefused) {
  expectSceneError(
      {}, {"volume.size=[100000,100000,100000]"},
      {"volume.size: 100000 x 100000 x 100000", "memory limit of 1073741824 voxels", "docs/scene-format.md"});
  expectSceneError({}, {"volume.size=[2048,2048,257]"}, {"volume.size", "memory limit"});  // just over 2^30
  EXPECT_NO_THROW(ercube::loadScene({}, {"volume.size=[2048,2048,256]"}));                 // exactly 2^30: allowed
  expectSceneError({}, {"camera.image=[4097,4096]"}, {"camera.image: 4097 x 4096", "memory limit of 16777216 pixels"});
  EXPECT_NO_THROW(ercube::loadScene({}, {"camera.image=[4096,4096]"}));
  EXPECT_NO_THROW(ercube::loadScene({}, {"camera.image=[16384,1024]"}));
  expectSceneError({}, {"camera.image=[0,0]"}, {"camera.image"});
  expectSceneError({}, {"volume.generator=sphre"}, {"volume.generator", "did you mean sphere?"});
  expectSceneError({}, {"volume.type=u32"}, {"volume.type", "\"u8\", \"u12\", \"u16\" or \"f32\""});
  expectSceneError({}, {"datapath.voxel_bits=7"}, {"datapath.voxel_bits", "[8, 16]"});
}

TEST(Scene, ErrorsCarryTheirExitCode) {
  auto code = [](const fs::path& f, const std::vector<std::string>& o) {
    try {
      ercube::loadScene(f, o);
    } catch (const ercube::Error& e) {
      return e.exitCode();
    }
    return 0;
  };
  EXPECT_EQ(code({}, {"camera.fov_deg=200"}), ercube::kExitDataErr);
  EXPECT_EQ(code({}, {"camera.fvo_deg=90"}), ercube::kExitDataErr);
  EXPECT_EQ(code({}, {"camera.fov_deg"}), ercube::kExitUsage);
  EXPECT_EQ(code({}, {"camera..fov_deg=1"}), ercube::kExitUsage);
  EXPECT_EQ(code(fs::temp_directory_path() / "ercube-no-such-scene.toml", {}), ercube::kExitNoInput);
  EXPECT_EQ(code({}, {"volume.file=\"/no/such/volume.nii\""}), ercube::kExitNoInput);
}

// Found by fuzz_scene (tests/fuzz/corpus/fuzz_scene/override-error-named-default): a bad value given
// with -p was reported against the scene file, or "<default>" without one.
TEST_F(SceneFiles, ValidationErrorsNameTheLayerThatSetTheKey) {
  expectSceneError({}, {"camera.eye=[128,1<8,-128]"}, {"-p camera.eye=[128,1<8,-128]: camera.eye: expected"});
  const fs::path f = write("s.toml", "[camera]\nfov_deg = 60.0\n");
  expectSceneError(f, {"render.method=sideways"}, {"-p render.method=sideways: render.method", "sideways"});
  expectSceneError(f, {"transfer={points=[[0,0,0,0,0]]}"}, {"-p transfer={points=[[0,0,0,0,0]]}: transfer.points"});
  // A value from the file is still the file's; the override of another key does not take the blame.
  const fs::path g = write("g.toml", "[camera]\nfov_deg = 200.0\n");
  expectSceneError(g, {"camera.image=[64,64]"}, {g.string() + ": camera.fov_deg"});
  // A later override of the same key takes it over, and a file key replaced by a table override too.
  expectSceneError(g, {"camera.fov_deg=300"}, {"-p camera.fov_deg=300: camera.fov_deg"});
  // [arch] keys, checked by archParams, too.
  expectSceneError({}, {"arch.pes=0"}, {"-p arch.pes=0: arch.pes: expected an integer"});
  expectSceneError(write("a.toml", "[arch]\nfifo_depth = 1\n"), {"arch.pes=4"}, {"a.toml: arch.fifo_depth"});
  // A quoted key may hold ':' (corpus/fuzz_scene/override-arch-key-with-colon).
  expectSceneError({}, {"arch.p!1979-05-27T07:32:00Zs=8"},
                   {"-p arch.p!1979-05-27T07:32:00Zs=8: arch.p!1979-05-27T07:32:00Zs: unknown key"});
  // An empty generator with no file was blamed on "<default>: volume" (corpus/fuzz_scene/override-empty-generator).
  expectSceneError({}, {"camera.fov_deg=90", "volume.generator="},
                   {"-p volume.generator=: volume.generator: expected checker", "empty string"});
  expectSceneError(write("e.toml", "[volume]\ngenerator = \"\"\n"), {}, {"e.toml: volume.generator: expected checker"});
}

// Found by fuzz_scene (corpus/fuzz_scene/override-with-newlines): a -p argument holding newlines
// gave a multi-line message (and its second line was silently ignored); TOML keys and strings with
// escaped newlines did the same. Messages stay one line, with control characters written \n, \xNN.
TEST_F(SceneFiles, MessagesStayOneLine) {
  expectSceneError({}, {"camera.fov_deg=90\nvolume.generator=sphere"},
                   {"-p camera.fov_deg=90\\nvolume.generator=sphere", "expected key=value on one line"});
  expectSceneError(write("k.toml", "[camera]\n\"fov\\ndeg\" = 1\n"), {},
                   {"camera.fov\\ndeg", "expected a key without control characters"});
  // A NUL cut the message short (corpus/fuzz_scene/override-arch-key-with-nul): "<default>: arch.\x02".
  expectSceneError({}, {std::string("arch.\x02\0pes=8", 12)},
                   {"-p arch.\\x02\\x00pes=8: arch.\\x02\\x00pes", "control characters"});
  expectSceneError(write("m.toml", "[render]\nmethod = \"e\\u0001r\\nx\"\n"), {}, {"render.method", "e\\x01r\\nx"});
}
