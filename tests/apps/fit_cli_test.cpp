// `axisid fit` through the binary: the provenance it writes into the model file (tool, version,
// date, the template's and every log's SHA-256, the options) and the --json summary.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "axisid/axis/file_io.hpp"
#include "axisid/axis/model_file.hpp"
#include "axisid/ident/log_io.hpp"
#include "axisid/ident/synthetic.hpp"
#include "test_support.hpp"

namespace axisid {
namespace {

namespace fs = std::filesystem;
using testing::run_axisid;

TEST(FitCli, TheModelFileRecordsTheInputsHashesTheToolAndTheOptions) {
  const fs::path dir = testing::temp_dir("fit-cli-provenance");
  const auto truth =
      axis::load_model_file(testing::source_dir() / "datasets/emps/idim_ls_reference.json");
  ident::GenerateOptions g;
  g.kind = ident::Excitation::chirp;
  g.duration = 3.0;
  g.amplitude = 0.01;
  g.chirp_f1 = 1.5;
  const fs::path log = dir / "chirp.csv";
  ident::write_log_csv(log, ident::generate_log(truth, g), true);
  const fs::path tmpl = testing::source_dir() / "datasets/emps/fit_template.json";
  const fs::path out = dir / "fitted.json";
  const auto r = run_axisid("fit --template '" + tmpl.string() + "' --log '" + log.string() +
                            "' --out '" + out.string() + "' --quiet --json --threads 1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto summary = nlohmann::json::parse(r.out);
  EXPECT_TRUE(summary.at("converged").get<bool>());
  EXPECT_NEAR(summary.at("parameters").at("M").get<double>(), 95.1089, 0.1);
  EXPECT_GT(summary.at("std").at("M").get<double>(), 0.0);

  const auto model = nlohmann::json::parse(testing::read_text(out));
  const auto& prov = model.at("provenance");
  EXPECT_EQ(prov.at("tool"), "axisid");
  EXPECT_FALSE(prov.at("version").get<std::string>().empty());
  EXPECT_FALSE(prov.at("date").get<std::string>().empty());
  EXPECT_EQ(prov.at("template").at("sha256"), sha256_hex(read_file(tmpl)));
  ASSERT_EQ(prov.at("logs").size(), 1u);
  EXPECT_EQ(prov.at("logs")[0].at("path"), log.string());
  EXPECT_EQ(prov.at("logs")[0].at("sha256"), sha256_hex(read_file(log)));
  const auto& opt = prov.at("options");
  EXPECT_EQ(opt.at("local"), "lm");
  EXPECT_EQ(opt.at("global_search"), "auto");
  EXPECT_EQ(opt.at("threads"), 1);
  EXPECT_EQ(opt.at("integrator"), "exact");
  // The fit's record: cost, termination, the free parameters.
  EXPECT_EQ(model.at("fit").at("termination"), "converged");
  EXPECT_EQ(model.at("fit").at("free_parameters").size(), 4u);  // Fc, offset, M, Fv (K fixed)
}

}  // namespace
}  // namespace axisid
