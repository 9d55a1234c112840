// From a validated sweep spec to stored jobs: the job graph of a campaign. This room sits between
// the spec (expansion, content keys) and the store (which keeps rows and knows neither).
//
// Expansion (gs::Expand) gives the shear jobs; each names its preparation by gs::PrepKey, and
// one preparation job is made per distinct PrepKey. Jobs are identified by gs::JobKey, so a
// job already stored by any campaign is linked, not created again.
#pragma once

#include <string>
#include <vector>

#include "base/status.h"
#include "spec/spec.h"
#include "store/store.h"

namespace gs::graph {

// Jobs run by something other than this engine (the test-only fake runner) get keys of their
// own, SHA-256 of "<runner version>:<key>", and their campaigns a spec identity of their own,
// so that their results are never taken for the engine's (whose keys name dem::kEngineVersion).
// Set once by the binary's entry point before anything is submitted; "" (the default) is the
// engine itself.
void SetKeyNamespace(std::string runner_version);
const std::string& KeyNamespace();
std::string NamespacedKey(const std::string& key);  // `key` itself without a namespace

// The preparation jobs (first, in order of first use) and the shear jobs of `spec`.
std::vector<store::NewJob> JobsOfSpec(const SweepSpec& spec);

// The jobs of the shear points `shear` (each a complete job, as Expand gives them): their
// preparations first, each once, then the shear jobs, keyed as JobsOfSpec keys them.
std::vector<store::NewJob> JobsOfPoints(const std::vector<dem::JobParams>& shear);

// The identity of a spec within its name: the submitted JSON with keys sorted (prefixed by the
// key namespace when there is one).
std::string CanonicalSpec(const SweepSpec& spec);

// Stores the campaign of a validated spec (the same name and spec give the same campaign).
base::Result<store::SubmitResult> SubmitSpec(store::Store& store, const SweepSpec& spec,
                                             int max_attempts = 3);

// Grows campaign `id` to `spec` (Store::ExtendCampaign), reusing what is stored by key. The spec
// must be the campaign's but for its grid: the same name, protocol (every field, defaults
// written out), preparation friction modes and fit range; and every point of the campaign must
// be in it (each axis of grid and system a superset: extend adds, never removes). Otherwise
// kInvalidArgument naming the first field that differs, with both values.
base::Result<store::ExtendResult> ExtendSpec(store::Store& store, std::int64_t id,
                                             const SweepSpec& spec, int max_attempts = 3);

}  // namespace gs::graph
