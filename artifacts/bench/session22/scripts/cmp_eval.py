import json
for n in ['eval_val','eval_val_no_history','eval_val_baseline_no_history','eval_val_physics','eval_val_baseline_no_map']:
    a=json.load(open(f'/tmp/s22/eval/v103_{n}.json')); b=json.load(open(f'artifacts/{n}.json'))
    ra, rb = a['refined'], b['refined']
    print(n, 'refined minJointFDE 0.10.3 %.9f 0.10.4 %.9f | baseline %.9f / %.9f | refined ADE %.9f / %.9f | MR %.6f / %.6f, paper %.6f / %.6f | scenes %d / %d' % (
        ra['minJointFDE'], rb['minJointFDE'], a['baseline']['minJointFDE'], b['baseline']['minJointFDE'], ra['minJointADE'], rb['minJointADE'],
        ra['minJointMR'], rb['minJointMR'], ra['minJointMR_paper'], rb['minJointMR_paper'], a['scenes'], b['scenes']))
