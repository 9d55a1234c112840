// web/plots.js in node, without a browser: the tick labels of log and linear axes, numbers in
// running text, and the pressure colour map agreed with scripts/figures.py.
import assert from "node:assert/strict";
import { test } from "node:test";

import { GsPlots } from "./common.mjs";

const labels = ticks => ticks.filter(t => t.label).map(t => t.label);

test("WebPlots.LogAxesTickEveryDecadeWithPowersOfTen", () => {
  const d = GsPlots.decades([5e-4, 0.02, 0.09]);
  assert.deepEqual([d.lo, d.hi, d.min, d.max], [-4, -1, 1e-4, 0.1]);
  assert.deepEqual(labels(GsPlots.logTicks(d.lo, d.hi)), ["10⁻⁴", "10⁻³", "10⁻²", "10⁻¹"]);
  // 60..300 (once 60.00/100.00/300.00): 10¹, 10², 10³ and unlabelled 2..9 x 10ⁿ between.
  const e = GsPlots.decades([60, 300]);
  const ticks = GsPlots.logTicks(e.lo, e.hi);
  assert.deepEqual(labels(ticks), ["10¹", "10²", "10³"]);
  assert.equal(ticks.length, 3 + 2 * 8);
  // A plateau just below a decade stays under the axis's top: the top is the next decade.
  assert.equal(GsPlots.decades([0.31, 0.33]).max, 1);
  assert.equal(GsPlots.decades([0.1, 1]).min, 0.1);
  // One decade: 2x and 5x are labelled too.
  assert.deepEqual(labels(GsPlots.logTicks(-1, 0)), ["10⁻¹", "2×10⁻¹", "5×10⁻¹", "10⁰"]);
  // Beyond eight decades every other decade is labelled.
  assert.deepEqual(labels(GsPlots.logTicks(-10, 0)), ["10⁻¹⁰", "10⁻⁸", "10⁻⁶", "10⁻⁴", "10⁻²", "10⁰"]);
});

test("WebPlots.LinearLabelsCarryTheDigitsTheirStepNeeds", () => {
  assert.deepEqual([0.24783, 0.24784, 0.24785].map(v => GsPlots.linearLabel(v, 1e-5)),
                   ["0.24783", "0.24784", "0.24785"]);
  assert.deepEqual([60, 80, 100].map(v => GsPlots.linearLabel(v, 20)), ["60", "80", "100"]);
  assert.deepEqual([0, 1e-4, 2e-4].map(v => GsPlots.linearLabel(v, 1e-4)), ["0", "10⁻⁴", "2×10⁻⁴"]);
  assert.deepEqual([3e9, 3.5e9].map(v => GsPlots.linearLabel(v, 5e8)), ["3×10⁹", "3.5×10⁹"]);
  assert.equal(GsPlots.linearLabel(-0.5, 0.5), "−0.5");
  assert.deepEqual([-2e-3, -1e-3].map(v => GsPlots.linearLabel(v, 1e-3)), ["−2×10⁻³", "−10⁻³"]);
});

test("WebPlots.NumbersInTextUseExponentsOutsideMilliToTenThousand", () => {
  assert.equal(GsPlots.sci(3940000000), "3.94×10⁹");
  assert.equal(GsPlots.sci(5e-4), "5×10⁻⁴");
  assert.equal(GsPlots.sci(1e-5), "10⁻⁵");
  assert.equal(GsPlots.sci(0.2478), "0.248");
  assert.equal(GsPlots.sci(1234), "1230");
  assert.equal(GsPlots.sci(9.996e9), "10¹⁰");
  assert.equal(GsPlots.sci(-2.5e-7), "−2.5×10⁻⁷");
});

test("WebPlots.PressureColourIsViridisOverLogPressureFromTenToMinusFiveToMinusOne", () => {
  assert.equal(GsPlots.VIRIDIS.length, 16);
  assert.equal(GsPlots.pressureColour(1e-5), "#440154");  // viridis(0)
  assert.equal(GsPlots.pressureColour(1e-1), "#fde725");  // viridis(1)
  assert.equal(GsPlots.pressureColour(1e-7), "#440154");  // clamped
  assert.equal(GsPlots.pressureColour(1), "#fde725");
  // t = 0.5 lies halfway between stops 7 and 8 (#23888e, #1f988b).
  assert.equal(GsPlots.pressureColour(1e-3), "#21908d");
  // A pressure's colour depends on itself only, not on the other pressures of a campaign.
  assert.equal(GsPlots.pressureT(5e-3), (Math.log10(5e-3) + 5) / 4);
});
